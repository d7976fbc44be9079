"""Reading, checking and repairing the MCAP traces that runs write (`hil trace ...`).

The trace format is the README's "The trace"; `hil.recorder` writes it. Modules:
`mcapfile` (record-level, cut-tolerant reading), `model` (topics and decoded messages),
`verify`, `check`, `recover`, `plot`, `export`, `diff`, `info`, and `canlog` (MCAP as a
python-can log format).
"""
