"""Tests of the Python package (run by .ci/run after `maturin develop`).

The CLI binary for the parity checks is $RATBRDF_BIN, else the workspace's
target/release/ratbrdf (built by `cargo test --release`).
"""

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import ratbrdf

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "data" / "retro-3M-jaune.dat"
BIN = Path(os.environ.get("RATBRDF_BIN", ROOT / "target" / "release" / "ratbrdf"))


def cli(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def fitted():
    return ratbrdf.fit(str(DATA), retro_half=True, dt=1.5)


def directions(n, seed=1):
    rng = np.random.default_rng(seed)
    def hemi(k):
        v = rng.normal(size=(k, 3))
        v[:, 2] = np.abs(v[:, 2]) + 1e-3
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    return hemi(n), hemi(n)


def test_read_data_and_errors(tmp_path):
    d = ratbrdf.read_data(DATA)
    assert len(d) == 7397 and d.param == "native" and d.nout == 1
    assert d.x.shape == (7397, 3) and d.y.shape == (7397, 1)
    with pytest.raises(OSError, match="No such file"):
        ratbrdf.read_data(tmp_path / "missing.dat")
    bad = tmp_path / "bad.dat"
    bad.write_text("#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0.1 0.2 x 1\n")
    with pytest.raises(ValueError, match=r"bad.dat:3: column 3: 'x' is not a number"):
        ratbrdf.read_data(bad)
    with pytest.raises(ValueError, match="invalid setting: tolerance dt must be > 0"):
        ratbrdf.fit(d, dt=-1.0)
    with pytest.raises(ValueError, match="invalid value 'polar' for param"):
        ratbrdf.fit(d, param="polar")


def test_fit_gives_the_cli_model_byte_for_byte(fitted, tmp_path):
    assert fitted.statuses == ["Fitted"]
    m = fitted.model
    assert m.parametrization == "back" and m.basis == "chebyshev" and m.prefactor == "cos-l-cos-v"
    py_json = tmp_path / "py.json"
    m.save(py_json)
    cli_json = tmp_path / "cli.json"
    out = cli("fit", DATA, "--retro-half", "--dt", "1.5", "-q", "-o", cli_json)
    assert out.returncode == 0, out.stderr
    assert py_json.read_bytes() == cli_json.read_bytes()
    rep = ratbrdf.report_dict(fitted)
    assert rep["verification"]["outside"] == 0


def test_fit_noise_and_nonneg_options_match_the_cli(tmp_path):
    rep = ratbrdf.fit(DATA, retro_half=True, dt=1.5, noise_aware=True, noise_neighbours=6, nonneg_proof=False)
    assert rep.statuses == ["Fitted"]
    py_json = tmp_path / "py.json"
    rep.model.save(py_json)
    cli_json = tmp_path / "cli.json"
    out = cli("fit", DATA, "--retro-half", "--dt", "1.5", "--noise-aware", "--noise-neighbours", "6",
              "--no-nonneg-proof", "-q", "-o", cli_json)
    assert out.returncode == 0, out.stderr
    text = py_json.read_bytes()
    assert text == cli_json.read_bytes()
    assert b'"6 1"' in text  # meta noise: 6 neighbours, factor 1
    assert b'"nonneg"' not in text


def test_fit_outlier_budget_matches_the_cli(tmp_path):
    rep = ratbrdf.fit(DATA, retro_half=True, dt=1.5, coeffs=14, np=4, max_outliers="1%")
    assert rep.statuses == ["Fitted"]
    py_json = tmp_path / "py.json"
    rep.model.save(py_json)
    cli_json = tmp_path / "cli.json"
    out = cli("fit", DATA, "--retro-half", "--dt", "1.5", "--coeffs", "14", "--np", "4",
              "--max-outliers", "1%", "-q", "-o", cli_json)
    assert out.returncode == 0, out.stderr
    text = py_json.read_bytes()
    assert text == cli_json.read_bytes()
    assert b'"outlier_budget"' in text and b'"26"' in text  # 1% of 2,644 samples
    with pytest.raises(ValueError):
        ratbrdf.fit(DATA, retro_half=True, dt=1.5, coeffs=14, np=4, max_outliers="100%")


def test_fit_term_families_and_pruning_match_the_cli(tmp_path):
    rep = ratbrdf.fit(DATA, retro_half=True, dt=1.5, terms="auto", prune=4)
    assert rep.statuses == ["Fitted"]
    py_json = tmp_path / "py.json"
    rep.model.save(py_json)
    cli_json = tmp_path / "cli.json"
    out = cli("fit", DATA, "--retro-half", "--dt", "1.5", "--terms", "auto", "--prune", "4", "-q", "-o", cli_json)
    assert out.returncode == 0, out.stderr
    assert py_json.read_bytes() == cli_json.read_bytes()
    with pytest.raises(ValueError):
        ratbrdf.fit(DATA, retro_half=True, dt=1.5, prune="some")
    with pytest.raises(ValueError):
        ratbrdf.fit(DATA, retro_half=True, dt=1.5, term_weights=[1.0, 2.0])


def test_eval_matches_the_cli_values_and_batches(fitted, tmp_path):
    m = fitted.model
    path = tmp_path / "m.rbrdf"
    m.save(path)
    vals = tmp_path / "v.dat"
    assert cli("eval", path, DATA, "--retro-half", "--values", vals).returncode == 0
    ours = np.loadtxt(vals, comments="#")
    d = ratbrdf.read_data(DATA)
    # Coordinates of the model's parametrization, through the CLI's convert.
    conv = tmp_path / "back.dat"
    assert cli("convert", DATA, conv, "--param", "back").returncode == 0
    x = np.loadtxt(conv, comments="#")[:, :3]
    np.testing.assert_array_equal(m.eval_coords(x), ours[:, 3])
    # Directions: the batch path equals the single-pair path of the CLI's evaluator to rounding.
    wi, wo = directions(1000)
    f = m.eval(wi, wo)
    assert f.shape == (1000,) and np.isfinite(f).all()
    np.testing.assert_allclose(m.eval_cos(wi, wo), f * wo[:, 2], rtol=1e-12, atol=1e-300)
    np.testing.assert_array_equal(m.eval_channels(wi, wo)[:, 0], f)
    # Non-contiguous input is accepted (copied), and gives the same values.
    wi2 = np.asfortranarray(wi)
    np.testing.assert_array_equal(m.eval(wi2, wo), f)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        m.eval(wi[:, :2], wo[:, :2])
    with pytest.raises(ValueError, match="channel 3 does not exist"):
        m.eval(wi, wo, channel=3)
    # Reload from bytes.
    assert ratbrdf.Model.from_bytes(path.read_bytes()).coeff_counts == m.coeff_counts


def test_eval_throughput_is_reported(fitted):
    m = fitted.model
    wi, wo = directions(1_000_000, seed=2)
    m.eval(wi[:1000], wo[:1000])
    t = time.perf_counter()
    m.eval(wi, wo)
    dt = time.perf_counter() - t
    print(f"\neval from Python: {1e6 / dt / 1e6:.1f} M pairs/s (1M pairs in {dt * 1e3:.1f} ms)")
    assert dt > 0


def test_progress_callback_and_its_errors():
    events = []
    r = ratbrdf.fit(str(DATA), retro_half=True, dt=1.5, progress=events.append)
    kinds = {e["kind"] for e in events}
    assert {"size_started", "split_done", "size_done"} <= kinds
    assert r.model is not None

    def boom(e):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        ratbrdf.fit(str(DATA), retro_half=True, dt=1.5, progress=boom)


def test_raw_one_d_rational_is_recovered(tmp_path):
    p = tmp_path / "r1.dat"
    xs = np.linspace(0.0, 4.0, 200)
    ys = (1 + 2 * xs + 0.5 * xs**2) / (1 + 0.3 * xs + 0.1 * xs**2)
    p.write_text("#DIM 1 1\n#PARAM_IN UNKNOWN\n" + "".join(f"{float(x)!r} {float(y)!r}\n" for x, y in zip(xs, ys)))
    m = ratbrdf.fit(p, dt=1e-6).model
    assert m.parametrization == "raw" and m.coeff_counts == [6]
    np.testing.assert_allclose(m.eval_coords(xs[:, None]), ys, rtol=1e-9)


def test_sampler(fitted):
    m = fitted.model
    s = ratbrdf.Sampler(m)
    n = 20000
    wi = np.tile([np.sin(0.5), 0.0, np.cos(0.5)], (n, 1))
    u = np.random.default_rng(3).random((n, 2))
    wo, pdf, w = s.sample(wi, u)
    assert wo.shape == (n, 3) and (pdf > 0).all()
    np.testing.assert_allclose(np.linalg.norm(wo, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(s.pdf(wi, wo), pdf)
    np.testing.assert_allclose(w, m.eval_cos(wi, wo) / pdf, rtol=1e-12)
    # Against cosine sampling, at equal sample counts: lower variance of the
    # estimate of the reflected integral.
    ct = np.sqrt(1 - u[:, 0])
    phi = 2 * np.pi * u[:, 1]
    st = np.sqrt(1 - ct**2)
    wc = np.stack([st * np.cos(phi), st * np.sin(phi), ct], axis=1)
    wcos = m.eval_cos(wi, wc) / (ct / np.pi)
    ratio = wcos.var() / w.var()
    print(f"\nvariance, cosine sampling / ratbrdf sampler: {ratio:.1f}")
    assert ratio > 5
    with pytest.raises(ValueError):
        ratbrdf.Sampler(m, theta_i_bins=0)


def test_pack_loading(fitted, tmp_path):
    fitted.model.save(tmp_path / "tape.json")
    (tmp_path / "scene.toml").write_text('[[material]]\nname = "tape"\nmodel = "tape.json"\n')
    out = cli("pack", tmp_path / "scene.toml", "-o", tmp_path / "scene.rbpack")
    assert out.returncode == 0, out.stderr
    p = ratbrdf.Pack.load(tmp_path / "scene.rbpack")
    assert p.names == ["tape"] and len(p) == 1
    wi, wo = directions(100)
    np.testing.assert_array_equal(p["tape"].eval(wi, wo), fitted.model.eval(wi, wo))
    with pytest.raises(KeyError, match="no material 'road'"):
        p["road"]
