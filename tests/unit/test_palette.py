"""The methods' palette: distinct colour-blind-safe hues, the same method the same colour everywhere."""

from opencsi.plots.palette import PALETTE, REFERENCE_GREY, method_colours


def test_methods_get_distinct_colours_and_keep_them_from_plot_to_plot():
    names = ["centroid", "knn", "paper-cnn", "mine", "paper-cnn+avg", "other", "knn+avg"]
    c = method_colours(names)
    assert c["centroid"] == REFERENCE_GREY
    assert c["knn"] != c["paper-cnn"] and c["paper-cnn+avg"] == c["paper-cnn"] and c["knn+avg"] == c["knn"]
    assert len({c[n] for n in ("centroid", "knn", "paper-cnn", "mine", "other")}) == 5
    assert method_colours(["paper-cnn", "mine"])["paper-cnn"] == c["paper-cnn"]
    assert len(set(PALETTE)) == len(PALETTE) == 16
    many = method_colours([f"m{i}" for i in range(9)])
    assert len(set(many.values())) == 9
