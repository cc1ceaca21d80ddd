"""Stage 2 in scenes: the MSQ masked transformer conditioned on text and stage 1's affordance
tokens (`frames`: the motion's start frame; `data`: training pairs; `train`: the trainer;
`generator`: the pipeline's `scene` generator)."""
