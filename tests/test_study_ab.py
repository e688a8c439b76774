"""The paired study A/B's module switch: what it accepts and what it refuses."""
import pytest


def test_study_ab_patch_names_what_it_expects():
    import foldvision.loop_component as C
    from foldvision.bench.study_ab import apply_patch

    with pytest.raises(SystemExit, match="package.module.NAME=VALUE"):
        apply_patch("WEAK_DENSITY_MAX")
    with pytest.raises(SystemExit, match="has no NOPE"):
        apply_patch("foldvision.centerline.NOPE=1")
    old = C.WEAK_DENSITY_MAX
    try:
        apply_patch("foldvision.loop_component.WEAK_DENSITY_MAX=0.25")
        assert C.WEAK_DENSITY_MAX == 0.25
    finally:
        C.WEAK_DENSITY_MAX = old
