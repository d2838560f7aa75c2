//! Accuracy of coverage textures (paper §3.3): takes random clipped edges (a, b) in the light,
//! produces the errors of the nearest / bilinear / quadrilinear lookups of `CoverageTexture`
//! against the exact `coverage_2d`, and of the textured variants (the paper's Fig. 12 two-colour
//! light and Fig. 13 "16 small lights") against brute-force sampling and `coverage_2d_textured`.
//! Run with `cargo test --release --test coverage_texture -- --nocapture` to see the tables.

use glam::Vec3;
use penumbra::coverage::texture::{CoverageTexture, Filter, Sampling, coverage_2d, coverage_2d_textured};
use penumbra::scene::LightTexture;

mod common;
use common::Rng;

impl Rng {
    fn inside(&mut self, hu: f64, hv: f64) -> [f64; 2] {
        [(2.0 * self.f() - 1.0) * hu, (2.0 * self.f() - 1.0) * hv]
    }
    /// A uniformly random point of ∂L (where most clipped endpoints lie).
    fn boundary(&mut self, hu: f64, hv: f64) -> [f64; 2] {
        let t = self.f() * 4.0 * (hu + hv);
        if t < 2.0 * hu {
            [-hu + t, -hv]
        } else if t < 2.0 * hu + 2.0 * hv {
            [hu, -hv + t - 2.0 * hu]
        } else if t < 4.0 * hu + 2.0 * hv {
            [hu - (t - 2.0 * hu - 2.0 * hv), hv]
        } else {
            [-hu, hv - (t - 4.0 * hu - 2.0 * hv)]
        }
    }
}

const HU: f64 = 1.0;
const HV: f64 = 0.6;
/// f(a, b) is discontinuous at a = O (the region then depends on the direction of b alone) and
/// its derivatives grow like 1/|a|, 1/|a|²: "regular" samples keep this far from O.
const R_O: f64 = 0.1;
const FILTERS: [Filter; 3] = [Filter::Nearest, Filter::Bilinear, Filter::Quadrilinear];

#[derive(Clone, Copy, Default, Debug)]
struct Stats {
    /// Max over all samples.
    max: f64,
    /// Max over "regular" samples: |a − b| > 2 texels, O farther than 1 texel from the chord's
    /// line and |a|, |b| > R_O (away from the three places where f is not smooth).
    max_regular: f64,
    mean: f64,
    /// Max over samples near each irregular place: |a − b| ≤ 2 texels; O within 1 texel of the
    /// chord's line; |a| or |b| ≤ R_O.
    max_near_ab: f64,
    max_near_line: f64,
    max_near_o: f64,
}

fn f32x2(p: [f64; 2]) -> [f32; 2] {
    p.map(|x| x as f32)
}

/// Distance from O to the line through a, b (infinite when a = b).
fn line_dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    (a[0] * d[1] - a[1] * d[0]).abs() / d[0].hypot(d[1])
}

/// Lookup errors vs the exact coverage; `boundary` draws both endpoints on ∂L instead of in L.
fn lookup_errors(n: usize, sampling: Sampling, boundary: bool, samples: usize) -> [Stats; 3] {
    let t = CoverageTexture::build_sampled(n, HU as f32, HV as f32, None, sampling);
    let mut r = Rng(0x51_7cc1_b727_220a ^ n as u64 ^ (boundary as u64) << 40);
    let texel = (2.0 * HU / n as f64).max(2.0 * HV / n as f64);
    let mut st = [Stats::default(); 3];
    for _ in 0..samples {
        let (a, b) = if boundary { (r.boundary(HU, HV), r.boundary(HU, HV)) } else { (r.inside(HU, HV), r.inside(HU, HV)) };
        let exact = coverage_2d(HU, HV, a, b);
        let near_ab = (a[0] - b[0]).hypot(a[1] - b[1]) <= 2.0 * texel;
        let near_line = line_dist(a, b) <= texel;
        let near_o = a[0].hypot(a[1]) <= R_O || b[0].hypot(b[1]) <= R_O;
        let regular = !(near_ab || near_line || near_o);
        for (k, f) in FILTERS.iter().enumerate() {
            let e = (t.lookup(f32x2(a), f32x2(b), *f)[0] as f64 - exact).abs();
            st[k].max = st[k].max.max(e);
            if regular {
                st[k].max_regular = st[k].max_regular.max(e);
            }
            if near_ab {
                st[k].max_near_ab = st[k].max_near_ab.max(e);
            }
            if near_line {
                st[k].max_near_line = st[k].max_near_line.max(e);
            }
            if near_o {
                st[k].max_near_o = st[k].max_near_o.max(e);
            }
            st[k].mean += e / samples as f64;
        }
    }
    st
}

fn print_table(title: &str, ns: &[usize], table: &[[Stats; 3]]) {
    println!("{title}");
    println!("{:>4} {:>13} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}", "n", "filter", "max", "near a=b", "near Ol", "near O", "max reg", "mean");
    for (i, &n) in ns.iter().enumerate() {
        for (k, f) in FILTERS.iter().enumerate() {
            let s = table[i][k];
            println!(
                "{n:>4} {:>13} {:>9.2e} {:>9.2e} {:>9.2e} {:>9.2e} {:>9.2e} {:>9.2e}",
                format!("{f:?}"),
                s.max,
                s.max_near_ab,
                s.max_near_line,
                s.max_near_o,
                s.max_regular,
                s.mean
            );
        }
    }
}

#[test]
fn untextured_lookup_errors_are_bounded_and_decrease_with_n() {
    let ns = [16usize, 32, 64];
    for sampling in [Sampling::Centres, Sampling::Nodes] {
        for boundary in [false, true] {
            let table: Vec<[Stats; 3]> = ns.iter().map(|&n| lookup_errors(n, sampling, boundary, 200_000)).collect();
            let title = format!(
                "{sampling:?}, endpoints {}: light {}×{}, 200k random (a, b)",
                if boundary { "on ∂L" } else { "in L" },
                2.0 * HU,
                2.0 * HV
            );
            print_table(&title, &ns, &table);
            // Bounds at n = 32 (regular max, mean): measured values × ≈1.5, see the tables.
            let bounds: [(f64, f64); 3] = match (sampling, boundary) {
                // measured: (7.3e-2, 6.5e-3), (5.9e-2, 4.6e-3), (1.07e-2, 9.5e-4)
                (Sampling::Centres, false) => [(0.11, 1.0e-2), (9e-2, 7e-3), (1.6e-2, 1.5e-3)],
                // measured: (2.8e-2, 5.1e-3), (2.2e-2, 4.6e-3), (1.5e-2, 3.9e-3): endpoints on ∂L
                // lie half a texel outside the outermost centres (clamped: first order in 1/n).
                (Sampling::Centres, true) => [(4.5e-2, 7.5e-3), (3.5e-2, 7e-3), (2.3e-2, 6e-3)],
                // measured: (7.0e-2, 6.7e-3), (5.9e-2, 4.7e-3), (7.9e-3, 8.8e-4)
                (Sampling::Nodes, false) => [(0.11, 1.0e-2), (9e-2, 7e-3), (1.2e-2, 1.3e-3)],
                // measured: (1.6e-2, 2.8e-3), (8.1e-3, 2.0e-3), (1.1e-7, 2.2e-5): for a, b on fixed
                // sides f is bilinear in their positions along the sides, and the nodes include the
                // corners, so quadrilinear is exact up to f32 rounding away from a = b.
                (Sampling::Nodes, true) => [(2.5e-2, 4e-3), (1.2e-2, 3e-3), (1e-6, 4e-5)],
            };
            for k in 0..3 {
                let s = table[1][k];
                assert!(
                    s.max_regular < bounds[k].0 && s.mean < bounds[k].1,
                    "{title}: {:?} at n = 32: {s:?} vs {:?}",
                    FILTERS[k],
                    bounds[k]
                );
            }
            for k in 0..3 {
                for i in 1..ns.len() {
                    assert!(table[i][k].mean < table[i - 1][k].mean, "{title}: {:?} mean must decrease with n: {table:?}", FILTERS[k]);
                    // (or already at f32 rounding: Nodes on ∂L interpolate exactly, see below)
                    let (m, m0) = (table[i][k].max_regular, table[i - 1][k].max_regular);
                    assert!(m < m0 || m < 1e-6, "{title}: {:?} max must decrease with n: {table:?}", FILTERS[k]);
                }
            }
        }
    }
}

fn two_colour() -> LightTexture {
    // Paper Fig. 12: left half red, right half blue. Row 0 at y = −hv (irrelevant here).
    let (w, h) = (16u32, 16u32);
    let texels = (0..w * h).map(|k| if k % w < w / 2 { Vec3::new(1.0, 0.0, 0.0) } else { Vec3::new(0.0, 0.0, 1.0) }).collect();
    LightTexture { width: w, height: h, texels }
}

fn sixteen_lights() -> LightTexture {
    // Paper Fig. 13: a 4×4 grid of small white squares on black (2×2 texels of every 4×4).
    let (w, h) = (16u32, 16u32);
    let texels = (0..w * h).map(|k| if (k % w) % 4 / 2 == 1 && (k / w) % 4 / 2 == 1 { Vec3::ONE } else { Vec3::ZERO }).collect();
    LightTexture { width: w, height: h, texels }
}

/// Midpoint sampling of the region `{orient(O,a,x) ≥ 0, orient(O,x,b) ≥ 0, orient(a,b,x) ≤ 0}`
/// on an m×m grid over L, weighted by the texel radiance (m a multiple of the texture size, so
/// every sample cell lies in one texel).
fn brute_textured(a: [f64; 2], b: [f64; 2], tex: &LightTexture, m: usize) -> [f64; 3] {
    let (w, h) = (tex.width as usize, tex.height as usize);
    let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
    let (mut sum, mut tot) = ([0.0f64; 3], [0.0f64; 3]);
    for jy in 0..m {
        for ix in 0..m {
            let x = [-HU + 2.0 * HU * (ix as f64 + 0.5) / m as f64, -HV + 2.0 * HV * (jy as f64 + 0.5) / m as f64];
            let t = tex.texels[(jy * h / m) * w + ix * w / m];
            let rad = [t.x as f64, t.y as f64, t.z as f64];
            let inside = cross(a, x) >= 0.0 && cross(x, b) >= 0.0 && cross([b[0] - a[0], b[1] - a[1]], [x[0] - a[0], x[1] - a[1]]) <= 0.0;
            for c in 0..3 {
                tot[c] += rad[c];
                if inside {
                    sum[c] += rad[c];
                }
            }
        }
    }
    std::array::from_fn(|c| if tot[c] > 0.0 { sum[c] / tot[c] } else { 0.0 })
}

#[test]
fn textured_exact_matches_brute_force_sampling() {
    let m = 512;
    for (name, tex) in [("two-colour", two_colour()), ("16 lights", sixteen_lights())] {
        let mut r = Rng(0xdead_beef_1234_5678);
        let (mut worst, mut nontrivial) = (0.0f64, 0);
        for _ in 0..60 {
            let (a, b) = (r.inside(HU, HV), r.inside(HU, HV));
            let e = coverage_2d_textured(HU, HV, a, b, &tex);
            let s = brute_textured(a, b, &tex, m);
            for c in 0..3 {
                worst = worst.max((e[c] - s[c]).abs());
            }
            if e[0] > 0.05 || e[2] > 0.05 {
                nontrivial += 1;
            }
            if name == "two-colour" {
                assert_eq!(e[1], 0.0, "a channel with no radiance gives 0");
            }
        }
        println!("{name}: coverage_2d_textured vs {m}² point sampling, 60 cases: max |Δ| = {worst:.2e}");
        assert!(nontrivial > 20, "{name}: {nontrivial}");
        // Midpoint sampling errs only in the cells the region's 3 straight sides cut
        // (≈ 3·m of m² cells, errors of random sign): measured 2.3e-4 (two-colour) and 1.5e-4
        // (16 lights); a wrong texel orientation or a missed texel errs by ≥ 1/64 of the light.
        assert!(worst < 2e-3, "{name}: {worst}");
    }
}

#[test]
fn textured_quadrilinear_lookup_vs_exact() {
    let ns = [16usize, 32, 64];
    for (name, tex, chans) in [("two-colour", two_colour(), [0usize, 2].as_slice()), ("16 lights", sixteen_lights(), [0usize].as_slice())] {
        for sampling in [Sampling::Centres, Sampling::Nodes] {
            for boundary in [false, true] {
                println!(
                    "{name}, {sampling:?}, endpoints {}: quadrilinear textured table vs coverage_2d_textured, 20k (a, b)",
                    if boundary { "on ∂L" } else { "in L" }
                );
                println!("{:>6} {:>10} {:>12} {:>10}", "n", "max", "max regular", "mean");
                let mut prev = Stats { mean: f64::INFINITY, ..Stats::default() };
                for n in ns {
                    let t = CoverageTexture::build_sampled(n, HU as f32, HV as f32, Some(&tex), sampling);
                    let texel = (2.0 * HU / n as f64).max(2.0 * HV / n as f64);
                    let mut r = Rng(0x1234_5678_9abc_def1 ^ boundary as u64);
                    let mut st = Stats::default();
                    let samples = 20_000;
                    for _ in 0..samples {
                        let (a, b) = if boundary { (r.boundary(HU, HV), r.boundary(HU, HV)) } else { (r.inside(HU, HV), r.inside(HU, HV)) };
                        let e = coverage_2d_textured(HU, HV, a, b, &tex);
                        let l = t.lookup(f32x2(a), f32x2(b), Filter::Quadrilinear);
                        let regular = (a[0] - b[0]).hypot(a[1] - b[1]) > 2.0 * texel
                            && line_dist(a, b) > texel
                            && a[0].hypot(a[1]) > R_O
                            && b[0].hypot(b[1]) > R_O;
                        for &c in chans {
                            let d = (l[c] as f64 - e[c]).abs();
                            st.max = st.max.max(d);
                            if regular {
                                st.max_regular = st.max_regular.max(d);
                            }
                            st.mean += d / (chans.len() * samples) as f64;
                        }
                        if name == "two-colour" {
                            assert_eq!(l[1], 0.0, "no green radiance: green coverage 0");
                        }
                    }
                    println!("{n:>6} {:>10.2e} {:>12.2e} {:>10.2e}", st.max, st.max_regular, st.mean);
                    assert!(st.mean < prev.mean, "{name} {sampling:?}: mean error must decrease with n");
                    if n == 32 {
                        // (regular max, mean) measured × ≈1.5; the irregular places are those of
                        // the untextured table (near a = b, chord line through O, near O).
                        let (bm, bmean) = match (name, sampling, boundary) {
                            ("two-colour", Sampling::Centres, false) => (3.5e-2, 2.2e-3), // 2.4e-2, 1.4e-3
                            ("two-colour", Sampling::Centres, true) => (4.6e-2, 6.6e-3),  // 3.1e-2, 4.4e-3
                            ("two-colour", Sampling::Nodes, false) => (3.6e-2, 2.1e-3),   // 2.4e-2, 1.4e-3
                            ("two-colour", Sampling::Nodes, true) => (6e-3, 1.3e-4),      // 4.0e-3, 8.5e-5
                            (_, Sampling::Centres, false) => (4.6e-2, 3.7e-3),            // 3.1e-2, 2.5e-3
                            (_, Sampling::Centres, true) => (4.6e-2, 6.3e-3),             // 3.1e-2, 4.2e-3
                            (_, Sampling::Nodes, false) => (4.7e-2, 3.8e-3),              // 3.2e-2, 2.5e-3
                            (_, Sampling::Nodes, true) => (1.2e-2, 5.1e-4),               // 8.3e-3, 3.4e-4
                        };
                        assert!(st.max_regular < bm && st.mean < bmean, "{name} {sampling:?} ∂L={boundary}: {st:?}");
                    }
                    prev = st;
                }
            }
        }
    }
}
