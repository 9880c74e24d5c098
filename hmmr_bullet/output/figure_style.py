"""The style of every figure: its colours, one per method and one per demonstrated type (both
kinds drawn together must stay apart, for colour-blind readers too), and text drawn as written
(:func:`literal_text`)."""

from __future__ import annotations

import functools

import matplotlib

from ..core.activation import methods as registered_methods

# Okabe-Ito (and Tol's indigo for hmmr_eq3, apart from the grey demonstrations): colours that
# colour-blind readers can tell apart; one colour per method in every figure
_COLOURS = {"gmm": "#E69F00", "calinon": "#009E73", "hmmr": "#CC79A7", "hmmr_fwdstar": "#D55E00",
            "hmmr_eq3": "#332288", "hmmr_maxproduct": "#56B4E9", "bcf": "#0072B2", "hmmr_delayed": "#882255"}


# for rules a user registers, in their order: each at least 25 (CIE76 Delta E) from every
# colour above and from the others (the shipped methods are at least 21 apart); black past them
_SPARE = ("#117777", "#EE3377", "#997700", "#AA4499", "#663333")


def method_colour(method: str) -> str:
    """The colour of ``method`` in every figure: a shipped method's own, a registered one's a
    spare colour by its place among the registered ones (black past the spares)."""
    if method in _COLOURS:
        return _COLOURS[method]
    added = [m for m in registered_methods() if m not in _COLOURS]
    k = added.index(method) if method in added else len(_SPARE)
    return _SPARE[k] if k < len(_SPARE) else "k"


#: demonstration colours per type (Tol's grey, sand, pale blue, rose): light, so the methods'
#: colours stay in front, and apart from each of them (a saturated cyan beside hmmr_maxproduct's
#: sky blue could not be told from it); the first three differ in lightness or along blue-yellow,
#: which every common colour-vision deficiency keeps (two pale yellows, as a decision map's
#: fills, could not be told apart)
TYPE_COLOURS = ("#999999", "#DDCC77", "#BBCCEE", "#CC6677")


def literal_text(draw):
    """Decorate a function that draws and saves a figure: every text it draws is literal. A
    ``$`` in what a user named (a type, the units, a model file) is a dollar sign, where
    matplotlib would read mathtext and fail on it after the CSVs were written."""
    @functools.wraps(draw)
    def drawing(*args, **kwargs):
        with matplotlib.rc_context({"text.parse_math": False}):
            return draw(*args, **kwargs)

    drawing.literal_text = True
    return drawing
