"""The offline pretest of a policy against a machine (``exact pretest``): fit the machine's valve model from its
bags with the workbench, run the policy closed loop on it in the virtual excavator, predict success, go / no-go.

``pretest`` (the stages), ``report`` (the self-contained HTML page), ``cli`` (the command line).
"""
