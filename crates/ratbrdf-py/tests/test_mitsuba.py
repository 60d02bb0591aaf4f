"""The Mitsuba 3 plugin (ratbrdf.mitsuba), in the scalar_rgb variant.

(a) its eval is the evaluator's value; (b) a rendered pixel matches the
rendering integral computed directly; (c) at equal samples per pixel, the
model's sampler gives a lower image error than cosine sampling.
"""

from pathlib import Path

import numpy as np
import pytest

import mitsuba as mi  # noqa: E402  (test.sh installs it: a missing module fails the suite)
mi.set_variant("scalar_rgb")

import ratbrdf  # noqa: E402
import ratbrdf.mitsuba  # noqa: E402,F401

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "data" / "retro-3M-jaune.dat"


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("m") / "tape.json"
    ratbrdf.fit(str(DATA), retro_half=True, dt=1.5).model.save(p)
    return p


def unit(theta, phi=0.0):
    return np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def test_plugin_eval_is_the_evaluator(model_path):
    m = ratbrdf.Model.load(model_path)
    b = mi.load_dict({"type": "ratbrdf", "filename": str(model_path)})
    ctx = mi.BSDFContext()
    rng = np.random.default_rng(5)
    for _ in range(200):
        v, l = unit(rng.uniform(0, 1.4), rng.uniform(-3, 3)), unit(rng.uniform(0, 1.4), rng.uniform(-3, 3))
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*v)
        got = b.eval(ctx, si, mi.Vector3f(*l))
        want = max(m.eval(l[None, :], v[None, :])[0], 0.0) * l[2]
        assert got[0] == pytest.approx(want, rel=1e-6, abs=1e-9)  # Mitsuba's Color3f is float32
        value, pdf = b.eval_pdf(ctx, si, mi.Vector3f(*l))
        assert pdf == pytest.approx(b.pdf(ctx, si, mi.Vector3f(*l)))
    with pytest.raises(Exception, match="channel 3 does not exist"):
        mi.load_dict({"type": "ratbrdf", "filename": str(model_path), "channel": 3})


def plane_scene(model_path, view, emitter, integrator, spp, sampling="ratbrdf", size=8):
    """An orthographic camera looking at a ratbrdf plane (z = 0) along -view."""
    origin = 4.0 * view
    return mi.load_dict({
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "orthographic",
            "to_world": mi.ScalarTransform4f().look_at(origin=origin.tolist(), target=[0, 0, 0], up=[0, 0, 1])
            @ mi.ScalarTransform4f().scale([0.2, 0.2, 1.0]),
            "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": spp, "seed": 7},
        },
        "plane": {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().scale([5.0, 5.0, 1.0]),
            "bsdf": {"type": "ratbrdf", "filename": str(model_path), "sampling": sampling},
        },
        "light": emitter,
    })


def test_rendered_pixel_matches_the_direct_integral(model_path):
    m = ratbrdf.Model.load(model_path)
    v, l = unit(0.55, np.pi), unit(0.45, np.pi)  # near retroreflection: light beside the camera
    scene = plane_scene(
        model_path, v, {"type": "directional", "direction": (-l).tolist(), "irradiance": {"type": "rgb", "value": 1.0}},
        {"type": "path", "max_depth": 2}, spp=4)
    img = np.array(mi.render(scene))
    assert np.isfinite(img).all() and (img >= 0).all()
    # Radiance from a directional light of irradiance 1: f_r(l, v) cos(theta_l).
    want = m.eval(l[None, :], v[None, :])[0] * l[2]
    assert want > 1.0  # the retro lobe
    np.testing.assert_allclose(img[4, 4], want, rtol=1e-4)


def test_sampler_beats_cosine_sampling_at_equal_samples(model_path):
    m = ratbrdf.Model.load(model_path)
    v = unit(0.5, np.pi)
    env = {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}
    direct = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
    # Reference: the reflected integral of f_r(l, v) cos(theta_l) over light directions, by the sampler.
    s = ratbrdf.Sampler(m)
    n = 2_000_000
    wi = np.tile(v, (n, 1))
    d, pdf, _ = s.sample(wi, np.random.default_rng(11).random((n, 2)))
    ref = np.mean(np.maximum(m.eval(d, wi), 0.0) * d[:, 2] / pdf)
    errs = {}
    for sampling in ("ratbrdf", "cosine"):
        img = np.array(mi.render(plane_scene(model_path, v, env, direct, spp=8, sampling=sampling, size=16)))[:, :, 0]
        assert np.isfinite(img).all() and (img >= 0).all()
        errs[sampling] = np.mean((img - ref) ** 2)
    ratio = errs["cosine"] / errs["ratbrdf"]
    print(f"\nimage MSE at 8 spp: cosine {errs['cosine']:.4g}, ratbrdf sampler {errs['ratbrdf']:.4g}, ratio {ratio:.1f}")
    assert ratio >= 5
