"""Where the project finds its configs, its real data and its shipped checkpoints.

- Configs: `msq_hsi/configs/`, package data that travels with an installed package (in a
  checkout, `configs/` at the top is a link to it, so edits there take effect).
- Data (`../shared/data` beside the checkout by default: CMU takes, furniture, text): a
  `data_root=` setting where a command has one, else the environment variable `MSQ_HSI_DATA`,
  else the checkout's neighbour. Code that needs the data asks `data_root()` and says clearly
  when it is absent.
- Checkpoints: a relative checkpoint path is tried against the working directory first, then
  against the checkout (so `checkpoints/msq-t2m` works from any folder of a clone).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]
DATA_ENV = "MSQ_HSI_DATA"


def config_dir() -> Path:
    """The folder of the hydra configs (module docstring)."""
    folder = Path(str(resources.files("msq_hsi") / "configs"))
    if not (folder / "demo.yaml").is_file():
        raise FileNotFoundError(f"the configs are missing: {folder} holds no demo.yaml; "
                                "reinstall msq-hsi")
    return folder


def config_file(*parts: str) -> Path:
    """A file under the config folder, e.g. `config_file("scales", "6.yaml")`."""
    return config_dir().joinpath(*parts)


def data_root(root: str | os.PathLike | None = None) -> Path:
    """The real-data folder: `root` if given, else $MSQ_HSI_DATA, else ../shared/data beside the
    checkout (which may not exist: callers check and say so)."""
    if root not in (None, ""):
        return Path(root).expanduser()
    env = os.environ.get(DATA_ENV)
    return Path(env).expanduser() if env else CHECKOUT.parent / "shared" / "data"


def checkpoint_path(path: str | os.PathLike) -> Path:
    """A checkpoint folder: absolute as given; relative against the working directory, else
    against the checkout (module docstring). The result may not exist; loaders say so."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p
    in_checkout = CHECKOUT / p
    return in_checkout if in_checkout.exists() else p
