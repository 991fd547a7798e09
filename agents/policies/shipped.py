"""Where the shipped files live: :mod:`agents.common.shipped` (re-exported here, where the policies
import it)."""

from agents.common.shipped import PRETRAINED_DIR, SHIPPED_ALGOS, SHIPPED_NAMES, SHIPPED_RECIPES, shipped_dir

__all__ = ["PRETRAINED_DIR", "SHIPPED_ALGOS", "SHIPPED_NAMES", "SHIPPED_RECIPES", "shipped_dir"]
