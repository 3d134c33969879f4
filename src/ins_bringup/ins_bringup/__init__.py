"""Bring-up of the INS graph (process launcher, launch file) and the `ins` command line (demo,
record, play, replay, info, recover, report).
"""
