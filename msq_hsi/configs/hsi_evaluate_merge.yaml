# hsi evaluate merge: shard folders -> one table (hsi.evaluate.cmd.MergeConfig)
inputs: []                # the shard folders (same settings)
out: outputs/evaluate_merged   # the merged folder: cases.jsonl, table, plots, worst.png
worst: 8                  # cases in worst.png (needs the dataset: synth sets only)
