//! Error metrics: takes a reference and a test buffer (V-buffer or luminance, row-major) and a
//! receiver mask, produces [`Metrics`] over the masked pixels — overall and restricted to the
//! reference's penumbra (`1e-6 < V_ref < 1 − 1e-6`), which is where soft shadow methods differ
//! (umbra and lit pixels are easy for every method).

use glam::Vec3;
use serde::Serialize;

/// Absolute error above which a pixel counts as an outlier.
pub const OUTLIER_THRESHOLD: f64 = 0.25;
/// Margin for "strictly between 0 and 1" in the penumbra definition.
pub const PENUMBRA_MARGIN: f64 = 1e-6;

/// Error of `test` against `reference` over the receiver pixels. Errors are `test − reference`.
/// With no pixels every error is 0 and `psnr_db` is +∞ (serialized as `null` in JSON).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean absolute error.
    pub mae: f64,
    /// Root-mean-square error.
    pub rmse: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// 99th percentile of the absolute error (nearest rank).
    pub p99_abs: f64,
    /// `10·log10(1 / MSE)` (peak value 1).
    pub psnr_db: f64,
    /// MAE over penumbra pixels (reference strictly between 0 and 1).
    pub penumbra_mae: f64,
    pub penumbra_rmse: f64,
    pub penumbra_max_abs: f64,
    pub penumbra_pixels: usize,
    /// Number of masked (receiver) pixels.
    pub receiver_pixels: usize,
    /// Receiver pixels with `|err| > 0.25`.
    pub outliers: usize,
}

/// Metrics of `test` against `reference` over pixels where `mask` is true.
///
/// # Panics
/// If the three slices differ in length.
pub fn compare(reference: &[f32], test: &[f32], mask: &[bool]) -> Metrics {
    assert_eq!(reference.len(), test.len(), "reference and test differ in size");
    assert_eq!(reference.len(), mask.len(), "mask differs in size");
    let mut abs = Vec::new();
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    let (mut psum, mut psum2, mut pmax, mut pn) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut outliers = 0;
    for ((&r, &t), &m) in reference.iter().zip(test).zip(mask) {
        if !m {
            continue;
        }
        let (r, t) = (r as f64, t as f64);
        let e = (t - r).abs();
        // A NaN in the test counts as the worst possible error.
        let e = if e.is_nan() { f64::INFINITY } else { e };
        abs.push(e);
        sum += e;
        sum2 += e * e;
        if e > OUTLIER_THRESHOLD {
            outliers += 1;
        }
        if r > PENUMBRA_MARGIN && r < 1.0 - PENUMBRA_MARGIN {
            psum += e;
            psum2 += e * e;
            pmax = pmax.max(e);
            pn += 1;
        }
    }
    let n = abs.len();
    if n == 0 {
        return Metrics { psnr_db: f64::INFINITY, ..Metrics::default() };
    }
    let mse = sum2 / n as f64;
    abs.sort_by(|a, b| a.total_cmp(b));
    let rank = ((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1;
    let per = |s: f64| if pn > 0 { s / pn as f64 } else { 0.0 };
    Metrics {
        mae: sum / n as f64,
        rmse: mse.sqrt(),
        max_abs: abs[n - 1],
        p99_abs: abs[rank],
        psnr_db: if mse > 0.0 { -10.0 * mse.log10() } else { f64::INFINITY },
        penumbra_mae: per(psum),
        penumbra_rmse: per(psum2).sqrt(),
        penumbra_max_abs: pmax,
        penumbra_pixels: pn,
        receiver_pixels: n,
        outliers,
    }
}

/// RGB version: compares the per-pixel channel mean `(r + g + b) / 3` of both buffers (for an
/// uncoloured light the channels are equal, so this is exactly the scalar V). Use
/// [`compare_rgb_channels`] for per-channel numbers.
pub fn compare_rgb(reference: &[Vec3], test: &[Vec3], mask: &[bool]) -> Metrics {
    let mean = |v: &[Vec3]| v.iter().map(|c| (c.x + c.y + c.z) / 3.0).collect::<Vec<f32>>();
    compare(&mean(reference), &mean(test), mask)
}

/// Per-channel metrics `[r, g, b]`.
pub fn compare_rgb_channels(reference: &[Vec3], test: &[Vec3], mask: &[bool]) -> [Metrics; 3] {
    let ch = |v: &[Vec3], k: usize| v.iter().map(|c| c[k]).collect::<Vec<f32>>();
    [0, 1, 2].map(|k| compare(&ch(reference, k), &ch(test, k), mask))
}

/// Rec. 709 luminance of linear RGB pixels (for image metrics).
pub fn luminance(rgb: &[Vec3]) -> Vec<f32> {
    rgb.iter().map(|c| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        let r = [0.0, 0.5, 1.0, 0.25, 0.9];
        let t = [0.0, 0.7, 0.6, 0.25, 0.0];
        let m = [true, true, true, true, false];
        let x = compare(&r, &t, &m);
        assert_eq!(x.receiver_pixels, 4);
        // errors: 0, 0.2, 0.4, 0
        assert!((x.mae - 0.15).abs() < 1e-6);
        assert!((x.rmse - (0.2f64 / 4.0).sqrt()).abs() < 1e-6);
        assert!((x.max_abs - 0.4).abs() < 1e-6);
        assert!((x.p99_abs - 0.4).abs() < 1e-6);
        assert!((x.psnr_db - (-10.0 * 0.05f64.log10())).abs() < 1e-4);
        assert_eq!(x.outliers, 1);
        // penumbra: reference 0.5 and 0.25 (1.0 and 0.0 are not, 0.9 is masked out)
        assert_eq!(x.penumbra_pixels, 2);
        assert!((x.penumbra_mae - 0.1).abs() < 1e-6);
        assert!((x.penumbra_max_abs - 0.2).abs() < 1e-6);
        assert!((x.penumbra_rmse - (0.04f64 / 2.0).sqrt()).abs() < 1e-6);
    }

    #[test]
    fn identical_and_empty() {
        let r = [0.3f32; 10];
        let x = compare(&r, &r, &[true; 10]);
        assert_eq!(x.mae, 0.0);
        assert_eq!(x.psnr_db, f64::INFINITY);
        let e = compare(&r, &[0.0; 10], &[false; 10]);
        assert_eq!(e.receiver_pixels, 0);
        assert_eq!(e.mae, 0.0);
    }

    #[test]
    fn p99_nearest_rank() {
        let r = vec![0.0f32; 200];
        let t: Vec<f32> = (0..200).map(|i| i as f32 / 1000.0).collect();
        let x = compare(&r, &t, &[true; 200]);
        // ceil(0.99·200) = 198 → the 198th smallest = 0.197
        assert!((x.p99_abs - 0.197).abs() < 1e-6, "{}", x.p99_abs);
    }

    #[test]
    fn nan_is_worst() {
        let x = compare(&[0.5], &[f32::NAN], &[true]);
        assert_eq!(x.max_abs, f64::INFINITY);
        assert_eq!(x.outliers, 1);
    }

    #[test]
    fn rgb_mean() {
        let r = [Vec3::new(1.0, 0.0, 0.5)];
        let t = [Vec3::new(0.7, 0.0, 0.5)];
        let x = compare_rgb(&r, &t, &[true]);
        assert!((x.mae - 0.1).abs() < 1e-6);
        let c = compare_rgb_channels(&r, &t, &[true]);
        assert!((c[0].mae - 0.3).abs() < 1e-6 && c[1].mae == 0.0);
    }
}
