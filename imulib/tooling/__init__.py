"""Build tooling of the compendium, below nothing of the science.

The science (:mod:`imulib` proper: sensors, logs, models, filters, Allan variance, the
simulation, plotting) never imports this subpackage; these modules drive it:

- :mod:`~imulib.tooling.notebooks`: the papermill runner behind ``make figures``;
- :mod:`~imulib.tooling.figures`: the figure map (``figures/FIGURES.csv``) and the figure
  regression (checksums, image comparison);
- :mod:`~imulib.tooling.publish`: the book site (``make html``) and the handouts;
- :mod:`~imulib.tooling.datacards`: the stand-ins' data cards (``data/standin/*.md``).
"""

# The compendium's checkout (imulib.layout.ROOT): the folders the tooling reads and writes
# (notebooks/, figures/, data/, docs/, build/) are there.
from ..layout import ROOT

__all__ = ["ROOT"]
