"""MSQ motion core: skeleton, motion I/O, representations, body-part scales, the multi-scale
tokenizer, the masked transformer, the motion tasks, training and evaluation. Depends on neither
`scenes` nor `hsi`."""

from msq.motion import Motion

__all__ = ["Motion"]
