"""Python tools of the tank HIL project behind scripts/hil: scenarios, runs, metrics, plots, reports.

Not called ``tankhil``: that name belongs to the LCM types generated into BUILD/lcmtypes/python.
"""
