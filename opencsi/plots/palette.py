"""One colour-blind-safe palette for the methods on every plot.

Colours are the Okabe–Ito set (Okabe & Ito 2008, "Color Universal Design"; the palette Wong 2011,
Nature Methods 8:441, recommends), then Paul Tol's "muted" qualitative set (Tol 2021, SRON technical
note "Colour schemes") for more methods: seven distinct hues before any repeats lightness, sixteen in all.
The centroid, the reference row, is always grey. A method keeps its colour from plot to plot because it is
looked up by name: built-ins have fixed places, other names take the free colours in the order given.
"""

from __future__ import annotations

from collections.abc import Iterable

#: Okabe–Ito without black (blue, orange, bluish green, vermillion, reddish purple, sky blue, yellow)
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442")
#: Paul Tol's muted set (indigo, cyan, teal, green, olive, sand, rose, wine, purple)
TOL_MUTED = (
    "#332288",
    "#88CCEE",
    "#44AA99",
    "#117733",
    "#999933",
    "#DDCC77",
    "#CC6677",
    "#882255",
    "#AA4499",
)
PALETTE = OKABE_ITO + TOL_MUTED
REFERENCE_GREY = "#7F7F7F"
#: fixed places of the built-ins most boards show, so knn and paper-cnn never share a hue
FIXED = {
    "paper-cnn": 0,
    "knn": 1,
    "inv-cnn": 2,
    "random-input": 3,
    "inv-mlp": 4,
    "large-scale": 5,
    "gated-knn": 6,
}


def method_colours(names: Iterable[str]) -> dict[str, str]:
    """``name -> hex colour`` for every name (a ``+avg`` variant takes its method's colour)."""
    names = list(dict.fromkeys(names))
    out: dict[str, str] = {}
    used = set()
    for n in names:
        base = n.split("+")[0]
        if base == "centroid":
            out[n] = REFERENCE_GREY
        elif base in FIXED:
            out[n] = PALETTE[FIXED[base]]
            used.add(FIXED[base])
    free = [i for i in range(len(PALETTE)) if i not in used and i not in FIXED.values()]
    free += [i for i in range(len(PALETTE)) if i not in free]
    bases: dict[str, str] = {}
    for n in names:
        if n in out:
            continue
        base = n.split("+")[0]
        if base not in bases:
            bases[base] = PALETTE[free[len(bases) % len(free)]]
        out[n] = bases[base]
    return out
