"""Training: the one loop of every trainer (`msq.train.loop`; beside it `resume`, the checkpoint
folder, `distributed`, DDP, and `csvlog`, the metrics CSV and curves), both trainers
(`train_tokenizer`: the MSQ tokenizer; `train_transformer`: the masked transformer and its length
estimator), their data (`data`: motion windows; `tokens`: token datasets) and the tokenizer's
evaluation (`evaluate`, with the figures of `metrics`). The evaluator's trainer is
`msq.eval.train_evaluator`."""
