"""The per-step log of a training run and its kept checkpoints.

``RUN/train_log.csv``: one row per optimisation step (written on rank 0, flushed at every checkpoint)::

    step, loss, l1, l2, kl, lr, backbone_lr, step_time_s, val_l1, val_l1_swing, ..., val_l1_bucket

``loss`` = the reconstruction term (``l1`` or ``l2``, as ``action_loss`` says; ``l2`` is empty on L1 runs) +
``kl_weight`` x ``kl``; ``l1`` is the masked L1 of the normalised chunks, logged on every run; ``lr`` and
``backbone_lr`` are the optimiser's learning rates at the step. The validation columns are filled on the steps the
run validated: ``val_l1`` normalised (as ``l1``), ``val_l1_<joint>`` in the action's data unit, named in the
column's suffix (``VAL_UNITS``: counts, effective lever, rad).

``RUN/tensorboard/``: the same scalars as TensorBoard event files (``train/loss``, ``train/l1``, ...,
``val/l1``, ``val/l1_<joint>``), read with ``tensorboard --logdir RUN`` or TensorBoard's ``EventAccumulator``.

A resumed run keeps the rows of the steps up to its checkpoint's and appends from there (rows of steps trained
after that checkpoint, lost with the interrupted process, are dropped; TensorBoard's ``purge_step`` does the same
for the event files).

``RUN/checkpoints/step_NNNNNNN.pt``: the last ``keep`` checkpoints (hard links of ``checkpoint.pt`` where the file
system allows, else copies); older ones are deleted. ``best.pt`` (lowest validation L1) is kept apart.
"""

from __future__ import annotations

import csv
import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from exact.constants import JOINT_NAMES

#: Column-name suffix of the per-joint validation L1 for each unit of ``train.evaluate``.
VAL_UNITS: dict[str, str] = {'counts': 'counts', 'effective lever': 'lever', 'rad': 'rad'}
#: The training columns of the CSV (each logged step).
TRAIN_COLUMNS: tuple[str, ...] = ('step', 'loss', 'l1', 'l2', 'kl', 'lr', 'backbone_lr', 'step_time_s')
#: Folder of the kept checkpoints inside the run directory.
CHECKPOINT_DIR = 'checkpoints'


def val_columns(unit: str) -> list[str]:
    """The validation columns for per-joint values in ``unit`` (a key of ``VAL_UNITS``)."""
    if unit not in VAL_UNITS:
        raise ValueError(f'unit {unit!r} is not one of {list(VAL_UNITS)}')
    return ['val_l1'] + [f'val_l1_{j}_{VAL_UNITS[unit]}' for j in JOINT_NAMES]


class TrainLog:
    """CSV + TensorBoard log of one run (rank 0); ``step`` once per optimisation step, ``flush`` at checkpoints."""

    def __init__(self, out_dir: str | Path, unit: str, start_step: int = 0, tensorboard: bool = True) -> None:
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / 'train_log.csv'
        self.columns = [*TRAIN_COLUMNS, *val_columns(unit)]
        kept = self._rows_up_to(start_step)
        self._file = open(self.path, 'w', newline='')  # noqa: SIM115 - open for the run, closed by close()
        self._csv = csv.DictWriter(self._file, fieldnames=self.columns, restval='')
        self._csv.writeheader()
        self._csv.writerows(kept)
        self._file.flush()
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(self.out_dir / 'tensorboard'), purge_step=start_step + 1 if start_step
                                     else None)

    def _rows_up_to(self, start_step: int) -> list[dict[str, str]]:
        if not start_step or not self.path.is_file():
            return []
        with open(self.path, newline='') as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != self.columns:
                raise ValueError(f'{self.path}: columns {reader.fieldnames} differ from this run\'s {self.columns}')
            return [row for row in reader if int(row['step']) <= start_step]

    def step(self, step: int, terms: Mapping[str, float], lrs: list[float], step_time: float,
             val: Mapping | None = None) -> None:
        """Log optimisation step ``step``: ``terms`` (loss, l1, kl and l2 if trained), the groups' learning
        rates, the step's time [s], and ``val`` (``train.evaluate``'s result) when it validated."""
        row: dict[str, object] = {'step': step, **{k: terms[k] for k in ('loss', 'l1', 'l2', 'kl') if k in terms},
                                  'lr': lrs[0], 'backbone_lr': lrs[-1], 'step_time_s': step_time}
        if val is not None:
            row.update(zip(self.columns[len(TRAIN_COLUMNS):], [val['l1'], *val['l1_per_joint']]))
        self._csv.writerow(row)
        if self._tb is not None:
            for key in ('loss', 'l1', 'l2', 'kl', 'lr', 'backbone_lr', 'step_time_s'):
                if key in row:
                    self._tb.add_scalar(f'train/{key}', float(row[key]), step)
            if val is not None:
                self._tb.add_scalar('val/l1', float(val['l1']), step)
                for joint, value in zip(JOINT_NAMES, val['l1_per_joint']):
                    self._tb.add_scalar(f'val/l1_{joint}', float(value), step)

    def flush(self) -> None:
        self._file.flush()
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
        if self._tb is not None:
            self._tb.close()


def keep_checkpoint(checkpoint: Path, step: int, keep: int) -> Path | None:
    """``RUN/checkpoints/step_<step>.pt`` as a hard link (else a copy) of ``checkpoint``; only the ``keep`` newest
    stay. None when ``keep`` is 0."""
    if keep <= 0:
        return None
    folder = checkpoint.parent / CHECKPOINT_DIR
    folder.mkdir(exist_ok=True)
    path = folder / f'step_{step:07d}.pt'
    path.unlink(missing_ok=True)
    try:
        os.link(checkpoint, path)
    except OSError:
        shutil.copyfile(checkpoint, path)
    for old in sorted(folder.glob('step_*.pt'))[:-keep]:
        old.unlink()
    return path
