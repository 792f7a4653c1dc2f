"""A task's id covers the code its method runs: a file plug-in and the modules it imports from its own
folder, and nothing else there."""

from opencsi.experiments.tasks import local_imports, method_source

PLUG = """
import numpy as np

from helper import offset_m
from . import tools


class Shifted:
    def fit(self, train, validation):
        self.c = train.position_m.mean(0) + offset_m()

    def predict(self, features):
        return np.repeat(self.c[None], len(features), 0)
"""


def test_editing_a_module_the_plug_in_imports_from_its_folder_changes_the_id(tmp_path):
    (tmp_path / "plug.py").write_text(PLUG)
    (tmp_path / "helper.py").write_text("import deeper\n\ndef offset_m():\n    return 0.1\n")
    (tmp_path / "deeper.py").write_text("X = 1\n")
    (tmp_path / "tools").mkdir()
    (tmp_path / "tools" / "__init__.py").write_text("")
    (tmp_path / "unrelated.py").write_text("Y = 2\n")
    spec = f"{tmp_path / 'plug.py'}:Shifted"
    assert [p.name for p in local_imports(tmp_path / "plug.py")] == ["deeper.py", "helper.py", "__init__.py"]
    first = method_source(spec)
    (tmp_path / "unrelated.py").write_text("Y = 3\n")
    assert method_source(spec) == first  # a file it does not import
    (tmp_path / "deeper.py").write_text("X = 2\n")  # imported through helper
    second = method_source(spec)
    assert second != first
    (tmp_path / "helper.py").write_text("import deeper\n\ndef offset_m():\n    return 0.2\n")
    assert method_source(spec) not in (first, second)
