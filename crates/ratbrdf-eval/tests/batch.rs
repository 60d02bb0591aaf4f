//! The batch evaluator (SIMD lanes, AVX when the CPU has it) returns, bit
//! for bit, what single calls return: for every parametrization, basis,
//! prefactor and output unit, on ordinary and on awkward inputs.

use ratbrdf_eval::basis::multi_indices;
use ratbrdf_eval::{Basis, Channel, ChannelStats, DomainMap, Model, OutputUnit, Parametrization, Poly, Prefactor};

/// A small deterministic generator (xorshift), so the test needs no crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

fn dir(rng: &mut Rng) -> [f64; 3] {
    let (t, p) = (rng.range(0.0, 1.5), rng.range(-3.2, 3.2));
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// A model with `n` terms in `P` and `Q` (or disjoint-ish index sets when
/// `shared` is false), small random coefficients and `Q` near 1.
#[allow(clippy::too_many_arguments)]
fn model(
    param: Parametrization,
    basis: Basis,
    prefactor: Prefactor,
    output: OutputUnit,
    caps: &[usize],
    n: usize,
    shared: bool,
    rng: &mut Rng,
) -> Model {
    let dim = param.dim();
    let idx = multi_indices(dim, caps, false, n).expect("enough terms");
    let (pi, qi) =
        if shared { (idx[..n / 2].to_vec(), idx.clone()) } else { (idx[n / 2..].to_vec(), idx[..n / 2 + 1].to_vec()) };
    let mut coeffs =
        |k: usize, first: f64| (0..k).map(|i| if i == 0 { first } else { rng.range(-0.05, 0.05) }).collect::<Vec<_>>();
    let p = Poly { coeffs: coeffs(pi.len(), 0.7), indices: pi };
    let q = Poly { coeffs: coeffs(qi.len(), 1.0), indices: qi };
    let (min, max) = match param {
        Parametrization::Cartesian => (vec![-1.0, -1.0, 0.0, -1.0, -1.0, 0.0], vec![1.0; 6]),
        Parametrization::Rusinkiewicz => (vec![0.0, 0.0, -3.2], vec![1.6, 1.6, 3.2]),
        _ => (vec![0.0, -1.6, -1.6], vec![1.5, 1.6, 1.6]),
    };
    let m = Model {
        parametrization: param,
        basis,
        prefactor,
        domain: DomainMap { min, max },
        output,
        channels: vec![Channel { name: "0".into(), p, q, stats: ChannelStats::default() }],
        meta: vec![],
    };
    m.check().unwrap();
    m
}

/// Pairs: ordinary directions, some below the surface, non-unit, NaN, zero,
/// grazing, at the normal, exactly retro, with tiny planar parts.
fn pairs(rng: &mut Rng, n: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut wi = vec![];
    let mut wo = vec![];
    for i in 0..n {
        let (mut l, mut v) = (dir(rng), dir(rng));
        match i % 23 {
            1 => v = [1e300, 0.0, 1e-300], // above the surface, but its normalised z underflows to 0
            3 => v[2] = -v[2],
            5 => l = [l[0] * 3.0, l[1] * 3.0, l[2] * 3.0],
            7 => v = [v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3],
            9 => l = [f64::NAN, 0.0, 1.0],
            11 => v = [0.0; 3],
            13 => v = l,
            15 => l = [0.0, 0.0, 1.0],
            17 => l = [1e-170, -1e-170, 1.0],
            19 => (l, v) = ([1.0, 0.0, 1e-300], [1.0, 0.0, 1e-300]),
            21 => v = [-l[0], -l[1], l[2]],
            _ => {}
        }
        wi.push(l);
        wo.push(v);
    }
    (wi, wo)
}

fn check(m: &Model, wi: &[[f64; 3]], wo: &[[f64; 3]]) {
    let ev = m.evaluator();
    let mut out = vec![0.0; wi.len()];
    let mut out_cos = vec![0.0; wi.len()];
    ev.eval_batch(0, wi, wo, &mut out);
    ev.eval_cos_batch(0, wi, wo, &mut out_cos);
    for i in 0..wi.len() {
        let (a, b) = (ev.eval(0, wi[i], wo[i]), ev.eval_cos(0, wi[i], wo[i]));
        assert_eq!(
            out[i].to_bits(),
            a.to_bits(),
            "{:?} {:?} pair {i}: {:?} {:?}: batch {} single {}",
            m.parametrization,
            m.basis,
            wi[i],
            wo[i],
            out[i],
            a
        );
        assert_eq!(out_cos[i].to_bits(), b.to_bits(), "{:?} cos pair {i}", m.parametrization);
        assert!(a.is_finite(), "{:?} {:?} pair {i}: {:?} {:?} -> {a}", m.parametrization, m.basis, wi[i], wo[i]);
    }
    // Channels at once agree with single channels.
    let mut all = [f64::NAN; 1];
    ev.eval_channels(wi[0], wo[0], &mut all);
    assert_eq!(all[0].to_bits(), ev.eval(0, wi[0], wo[0]).to_bits());
}

#[test]
fn batch_equals_single_calls_everywhere() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    // 203 pairs: not a multiple of the lane count, so the tail is exercised too.
    let (wi, wo) = pairs(&mut rng, 203);
    let outputs = [OutputUnit::InvSteradian, OutputUnit::InvSteradianCosineFactor];
    for param in Parametrization::ALL {
        for basis in Basis::ALL {
            for (k, prefactor) in Prefactor::ALL.into_iter().enumerate() {
                let (caps, n): (Vec<usize>, usize) =
                    if param == Parametrization::Cartesian { (vec![2; 6], 40) } else { (vec![2, 6, 6], 48) };
                let m = model(param, basis, prefactor, outputs[k % 2], &caps, n, k != 1, &mut rng);
                check(&m, &wi, &wo);
            }
        }
        // Degrees up to 2, 4, 4 (the 48-coefficient fits): single calls take
        // the products of a term's factors from a table.
        if param != Parametrization::Cartesian {
            for basis in Basis::ALL {
                let m = model(
                    param,
                    basis,
                    Prefactor::CosLCosV,
                    OutputUnit::InvSteradianCosineFactor,
                    &[2, 4, 4],
                    31,
                    true,
                    &mut rng,
                );
                check(&m, &wi, &wo);
            }
            // High degrees take the long rows.
            let m = model(
                param,
                Basis::Chebyshev,
                Prefactor::None,
                OutputUnit::InvSteradian,
                &[6, 20, 20],
                150,
                true,
                &mut rng,
            );
            check(&m, &wi, &wo);
        }
    }
}

#[test]
fn batch_equals_single_calls_on_the_reference_model() {
    let m = ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
    let mut rng = Rng(7);
    let (wi, wo) = pairs(&mut rng, 4099);
    check(&m, &wi, &wo);
}

#[test]
fn batch_handles_uneven_slices() {
    let m = ratbrdf_eval::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/reference-model.rbrdf")).unwrap();
    let ev = m.evaluator();
    let mut rng = Rng(11);
    let (wi, wo) = pairs(&mut rng, 20);
    let mut out = vec![-1.0; 30];
    ev.eval_batch(0, &wi[..13], &wo, &mut out);
    for i in 0..13 {
        assert_eq!(out[i].to_bits(), ev.eval(0, wi[i], wo[i]).to_bits());
    }
    assert!(out[13..].iter().all(|&x| x == -1.0), "entries past the common length are left alone");
}

#[test]
fn all_channels_at_once_equal_single_channels() {
    let mut rng = Rng(5);
    let mut m = model(
        Parametrization::Back,
        Basis::Legendre,
        Prefactor::CosLCosV,
        OutputUnit::InvSteradian,
        &[2, 6, 6],
        30,
        true,
        &mut rng,
    );
    for (k, name) in ["g", "b"].into_iter().enumerate() {
        let mut c = m.channels[0].clone();
        c.name = name.into();
        for a in &mut c.p.coeffs {
            *a *= 1.1 + 0.2 * k as f64;
        }
        m.channels.push(c);
    }
    let ev = m.evaluator();
    let (wi, wo) = pairs(&mut rng, 50);
    let mut per_channel: Vec<Vec<f64>> = vec![vec![0.0; wi.len()]; 3];
    for (ch, out) in per_channel.iter_mut().enumerate() {
        ev.eval_batch(ch, &wi, &wo, out);
    }
    // Interleaved, with a slice one entry short: the last pair is left out.
    let mut interleaved = vec![-1.0; 3 * wi.len() - 1];
    ev.eval_channels_batch(&wi, &wo, &mut interleaved);
    assert_eq!(interleaved[3 * (wi.len() - 1) - 1].to_bits(), per_channel[2][wi.len() - 2].to_bits());
    assert!(interleaved[3 * (wi.len() - 1)..].iter().all(|&x| x == -1.0));
    for i in 0..wi.len() {
        let mut rgb = [0.0; 3];
        ev.eval_channels(wi[i], wo[i], &mut rgb);
        for ch in 0..3 {
            assert_eq!(rgb[ch].to_bits(), ev.eval(ch, wi[i], wo[i]).to_bits());
            assert_eq!(per_channel[ch][i].to_bits(), rgb[ch].to_bits());
            if i + 1 < wi.len() {
                assert_eq!(interleaved[3 * i + ch].to_bits(), rgb[ch].to_bits(), "pair {i} channel {ch}");
            }
        }
        assert!(rgb[0] == 0.0 || rgb[0] != rgb[1], "channels differ");
    }
}
