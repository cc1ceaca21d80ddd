"""The ground floor every package stands on: atomic file output (`msq_hsi.atomic`) and where the
project's configs, data and checkpoints live (`msq_hsi.paths`). It imports none of msq, scenes,
affordance or hsi, so all four can import it."""
