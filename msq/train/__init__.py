"""Training loops: `msq.train.train_tokenizer` (the MSQ tokenizer), with its data and metrics."""
