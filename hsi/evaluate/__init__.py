"""Batch evaluation of the scene pipeline: `hsi evaluate` (cases.py the datasets and the
selection, figures.py what is measured, run.py one case and the records file, execute.py local
processes or Ray, table.py the table, plots.py the pictures, cmd.py the verbs)."""
