"""The page's render scale: the script each choice sends for each view, run in a page with a stated WebGL renderer."""

import pytest

from telemanip_app.picture_resolution import (
    AUTO_FAST_MS,
    AUTO_MAX_RATIO,
    AUTO_MIN_RATIO,
    AUTO_SLOW_MS,
    CHOICES,
    ROOM_SOFTWARE_SCALE,
    SCALES,
    SOFTWARE_SCALE,
    scale_script,
)

#: the scripts run in the session's chromium: with the browser tests, on their one worker (tests/conftest.py)
pytestmark = pytest.mark.browser

#: A page with viser's dev-settings store and a WebGL whose renderer has the given name (devicePixelRatio 2).
STUB_PAGE = """([name, script]) => {
  const store = { state: { fixedDpr: "untouched" }, set(patch) { Object.assign(this.state, patch); } };
  window.__viserTestpoints = { devSettings: store };
  delete window.__telemanipSoftwareWebgl;
  Object.defineProperty(window, "devicePixelRatio", { value: 2, configurable: true });
  const real = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function () {
    return {
      getExtension: (ext) => (ext === "WEBGL_debug_renderer_info" ? { UNMASKED_RENDERER_WEBGL: 37446 } : null),
      getParameter: (p) => (p === 37446 ? name : null),
    };
  };
  new Function(script)();
  HTMLCanvasElement.prototype.getContext = real;
  return store.state.fixedDpr;
}"""


def test_every_choice_has_a_script_and_an_unknown_one_is_refused_by_name():
    assert CHOICES[0] == "auto" and set(CHOICES[1:]) == set(SCALES)
    assert "let scale = 0.5;" in scale_script("1/2") and "let scale = 1.0;" in scale_script("full")
    assert 'let scale = "auto";' in scale_script("auto") and "let scale = null;" in scale_script(None)
    with pytest.raises(ValueError, match=r"'2x' is not one of auto, full, 1/2, 1/4"):
        scale_script("2x")
    with pytest.raises(ValueError, match=r"view 'hall' is not one of scope, room"):
        scale_script("auto", view="hall")


@pytest.fixture(scope="module")
def page(browser):
    """A blank page of the session's chromium (a Playwright of this module's own would start a second event
    loop in the process: refused where the browser tests' one runs)."""
    page = browser.new_page()
    page.goto("about:blank")
    yield page
    page.close()


@pytest.mark.parametrize(
    ("renderer", "choice", "ratio"),
    [
        ("ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)", "auto", 2 * SOFTWARE_SCALE),
        ("llvmpipe (LLVM 15.0.6, 256 bits)", "auto", 2 * SOFTWARE_SCALE),
        ("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)", "auto", 2.0),
        ("ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)", "full", 2.0),
        ("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)", "1/2", 1.0),
        ("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)", "1/4", 0.5),
        ("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)", None, None),  # viser's own again
    ],
)
def test_the_script_sets_the_pages_pixel_ratio_to_the_scale_times_the_screens(page, renderer, choice, ratio):
    assert page.evaluate(STUB_PAGE, [renderer, scale_script(choice)]) == ratio


SWIFTSHADER = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)"
GPU = "ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)"


@pytest.mark.parametrize(
    ("renderer", "choice", "ratio"),
    [
        (SWIFTSHADER, "auto", 2 * ROOM_SOFTWARE_SCALE),  # a half in software
        (GPU, "auto", None),  # on a GPU the room keeps viser's own adaptive ratio
        (GPU, "1/4", 0.5),  # a fixed choice is the same in either view
        (SWIFTSHADER, "full", 2.0),
    ],
)
def test_the_rooms_script_halves_the_ratio_in_software_and_leaves_a_gpu_page_its_own(page, renderer, choice, ratio):
    assert page.evaluate(STUB_PAGE, [renderer, scale_script(choice, view="room")]) == ratio


def test_a_page_without_visers_settings_store_is_left_alone(page):
    """A viser release without the store: the script does nothing rather than throw in the page."""
    assert page.evaluate(f"() => {{ delete window.__viserTestpoints; {scale_script('auto')} return 1; }}") == 1


@pytest.mark.parametrize(
    ("renderer", "choice", "view", "adapts"),
    [
        (SWIFTSHADER, "auto", "scope", True),  # in software the picture's scale follows its frame time
        (SWIFTSHADER, "auto", "room", False),  # the room keeps its half
        (SWIFTSHADER, "1/4", "scope", False),  # a fixed choice stays fixed
        (GPU, "auto", "scope", False),  # on a GPU: full, fixed
    ],
)
def test_auto_in_software_lets_the_picture_follow_its_frame_time_between_bounds(page, renderer, choice, view, adapts):
    page.evaluate(STUB_PAGE, [renderer, scale_script(choice, view)])
    auto = page.evaluate("() => window.__telemanipAutoScale")
    if not adapts:
        assert auto is None
        return
    assert auto["scale"] == SOFTWARE_SCALE  # where it starts
    assert auto["min"] == pytest.approx(AUTO_MIN_RATIO * SOFTWARE_SCALE)
    assert auto["max"] == pytest.approx(AUTO_MAX_RATIO * SOFTWARE_SCALE)
    assert (auto["fastMs"], auto["slowMs"]) == (AUTO_FAST_MS, AUTO_SLOW_MS)
