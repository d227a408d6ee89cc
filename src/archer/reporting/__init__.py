"""What the stored results say: metrics, tables and figures, read from a results store only.

Imported by the command line and the studies; nothing below them (runs, results, tasks,
learners) imports it.
"""
