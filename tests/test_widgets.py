"""The chapters' knobs: a static call and a settings grid by default, one live panel when asked."""

import base64
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from imulib.widgets import Slider, knob_panel, knobs, settings_grid  # noqa: E402


def test_static_call_uses_every_default():
    seen = {}

    def draw(q, r, form):
        seen.update(q=q, r=r, form=form)
        return q * r

    out = knobs(draw, grid=False, q=Slider(1e-3, 1e-6, 1.0, log=True), r=Slider(0.5, 0.0, 1.0),
                form=["continuous", "discrete"])  # fmt: skip
    assert seen == {"q": 1e-3, "r": 0.5, "form": "continuous"} and out == pytest.approx(5e-4)


def test_interactive_displays_one_panel_and_returns_nothing(monkeypatch):
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda *objs: shown.extend(objs))
    out = knobs(lambda q: None, interactive=True, q=Slider(1e-2, 1e-4, 1.0, log=True))
    # A cell ending in knobs(...) must not show the panel a second time as its value.
    assert out is None and len(shown) == 1 and type(shown[0]).__name__ == "interactive"


def test_panel_builds_sliders_at_the_defaults():
    calls = []
    panel = knob_panel(lambda q, form: calls.append((q, form)),
                       q=Slider(1e-2, 1e-4, 1.0, log=True), form=["a", "b"])  # fmt: skip
    values = {w.description: w.value for w in panel.children[:-1]}
    assert values["q"] == pytest.approx(1e-2) and values["form"] == "a"
    assert calls[0] == (pytest.approx(1e-2), "a")  # interactive runs the function once at start


def test_grid_settings_straddle_the_default():
    # halfway on the slider's own scale: geometric for log sliders, arithmetic otherwise
    assert Slider(1e-4, 1e-8, 1.0, log=True).settings() == pytest.approx([1e-6, 1e-4, 1e-2])
    assert Slider(0.5, 0.0, 1.0).settings() == pytest.approx([0.25, 0.5, 0.75])
    assert Slider(0.5, 0.0, 1.0, grid=(0.1,)).settings() == [0.1, 0.5]


def test_grid_draws_one_figure_per_setting_with_its_caption():
    drawn = []

    def draw(q, form):
        drawn.append((q, form))
        fig, ax = plt.subplots(figsize=(2, 1))
        ax.plot([0, 1], [0, q])
        plt.show()

    before = plt.get_fignums()
    grid = settings_grid(draw, q=Slider(1e-4, 1e-8, 1.0, log=True, description="q"),
                         form=["continuous", "discrete"])  # fmt: skip
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', grid)
    captions = re.findall(r"<figcaption[^>]*>([^<]+)</figcaption>", grid)
    # 3 settings of q + 2 of form, the default drawn once and reused: 4 distinct calls
    assert len(images) == 5 and len(drawn) == 4
    assert captions == ["q = 1e-06", "q = 0.0001 (default)", "q = 0.01",
                        "form = continuous (default)", "form = discrete"]  # fmt: skip
    assert all(base64.b64decode(i).startswith(b"\x89PNG") for i in images)
    assert plt.get_fignums() == before  # every figure it opened is closed


@pytest.mark.parametrize(
    "bad",
    [
        dict(value=2.0, low=0.0, high=1.0),
        dict(value=0.5, low=0.0, high=1.0, log=True),
        dict(value=0.5, low=0.0, high=1.0, grid=(2.0,)),
    ],
)
def test_bad_sliders(bad):
    with pytest.raises(ValueError):
        Slider(**bad)
