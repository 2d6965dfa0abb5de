"""Structure metrics of the core library (issue 17's before / after): function lengths, imports inside functions.

    tools/run.sh python tools/code_metrics.py [--top 10]

Prints the longest functions of src/exact/exact, the number of ``import`` statements inside functions (per file,
the worst first), and how often the repeated definitions named in issue 17 occur.
"""

from __future__ import annotations

import argparse
import ast
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / 'src' / 'exact' / 'exact'


def functions(path: Path):
    """(qualified name, first line, length in lines) of every function in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    out = []

    def walk(node, prefix=''):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((f'{prefix}{child.name}', child.lineno, child.end_lineno - child.lineno + 1))
                walk(child, f'{prefix}{child.name}.')
            elif isinstance(child, ast.ClassDef):
                walk(child, f'{prefix}{child.name}.')
    walk(tree)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--top', type=int, default=10, help='how many of the longest functions to list')
    args = parser.parse_args(argv)
    files = sorted(CORE.rglob('*.py'))
    funcs = [(f'{p.relative_to(CORE)}:{name}', line, n) for p in files for name, line, n in functions(p)]
    funcs.sort(key=lambda x: -x[2])
    print(f'longest functions in the core ({len(funcs)} functions, {len(files)} files):')
    for name, line, n in funcs[:args.top]:
        print(f'  {n:4d} lines  {name} (line {line})')
    print(f'functions over 120 lines: {sum(n > 120 for *_, n in funcs)}')
    # nested functions are counted in their parent as well: count each import statement once
    per_file = Counter()
    for p in files:
        tree = ast.parse(p.read_text(), str(p))
        seen = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for sub in ast.walk(node):
                    if isinstance(sub, (ast.Import, ast.ImportFrom)):
                        seen.add(id(sub))
        if seen:
            per_file[str(p.relative_to(CORE))] = len(seen)
    print(f'imports inside functions in the core: {sum(per_file.values())}')
    for name, n in per_file.most_common(5):
        print(f'  {n:4d}  {name}')
    text = {p: p.read_text() for p in files}
    for label, pattern in (('TASKS definitions', r'^\s*TASKS\s*[:=]'), ('json_safe definitions', r'def _?json_safe\b'),
                           ('N_JOINTS definitions', r'^\s*N_JOINTS\s*[:=]')):
        n = sum(len(re.findall(pattern, t, re.M)) for t in text.values())
        print(f'{label}: {n}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
