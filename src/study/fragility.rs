//! Lognormal fragility curves fitted by maximum likelihood.
//!
//! P(exceed | a) = Phi(ln(a / theta) / beta) for an intensity a (here PGA): a probit model
//! in ln a, p = Phi(b0 + b1 ln a) with beta = 1 / b1 and theta = exp(-b0 / b1). Its
//! log-likelihood over binary outcomes is concave in (b0, b1), so Newton's method with step
//! halving converges from any start (Baker 2015, "Efficient analytical fragility function
//! fitting using dynamic structural analysis", Earthquake Spectra 31(1), eq. 11).

use serde::Serialize;

/// A fitted fragility curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Fragility {
    /// Median capacity theta: the intensity with a 50 % probability of exceedance.
    pub median: f64,
    /// Logarithmic standard deviation beta (dispersion).
    pub dispersion: f64,
    /// Log-likelihood at the fit.
    pub log_likelihood: f64,
}

/// Why no curve can be fitted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FragilityError {
    /// Fewer than two distinct intensities, or intensities that are not positive.
    #[error("a fragility fit needs runs at two or more distinct positive intensities")]
    TooFewLevels,
    /// Every run exceeded, or none did, or the outcomes separate perfectly by intensity:
    /// the likelihood has no finite maximum.
    #[error("the outcomes do not overlap in intensity ({exceeded} of {runs} runs exceeded): no finite maximum-likelihood fit")]
    Separated {
        /// Runs that exceeded.
        exceeded: usize,
        /// All runs.
        runs: usize,
    },
}

/// The standard normal distribution function.
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// ln Phi(z), accurate far in the lower tail.
fn ln_cdf(z: f64) -> f64 {
    if z > -30.0 {
        normal_cdf(z).ln()
    } else {
        // Mills ratio asymptote: Phi(z) ~ phi(z) / -z.
        -0.5 * z * z - (-z).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
    }
}

/// phi(z) / Phi(z) without underflow.
fn inverse_mills(z: f64) -> f64 {
    if z > -30.0 {
        normal_pdf(z) / normal_cdf(z)
    } else {
        -z
    }
}

fn log_likelihood(b: [f64; 2], data: &[(f64, bool)]) -> f64 {
    data.iter()
        .map(|&(x, y)| {
            let z = b[0] + b[1] * x;
            if y {
                ln_cdf(z)
            } else {
                ln_cdf(-z)
            }
        })
        .sum()
}

/// Fits the lognormal fragility to `(intensity, exceeded)` outcomes.
pub fn fit_lognormal(outcomes: &[(f64, bool)]) -> Result<Fragility, FragilityError> {
    let data: Vec<(f64, bool)> = outcomes
        .iter()
        .filter(|(a, _)| *a > 0.0 && a.is_finite())
        .map(|&(a, y)| (a.ln(), y))
        .collect();
    let mut levels: Vec<f64> = data.iter().map(|d| d.0).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    if levels.len() < 2 || data.len() < outcomes.len() {
        return Err(FragilityError::TooFewLevels);
    }
    let exceeded = data.iter().filter(|d| d.1).count();
    // Perfect separation (including all or none exceeding): the MLE runs to infinity.
    let lowest_yes = data
        .iter()
        .filter(|d| d.1)
        .map(|d| d.0)
        .fold(f64::INFINITY, f64::min);
    let highest_no = data
        .iter()
        .filter(|d| !d.1)
        .map(|d| d.0)
        .fold(f64::NEG_INFINITY, f64::max);
    if lowest_yes > highest_no {
        return Err(FragilityError::Separated {
            exceeded,
            runs: data.len(),
        });
    }
    // Start: median at the mean log intensity, beta 0.5.
    let mean = data.iter().map(|d| d.0).sum::<f64>() / data.len() as f64;
    let mut b = [-mean / 0.5, 1.0 / 0.5];
    let mut ll = log_likelihood(b, &data);
    for _ in 0..100 {
        // Gradient and Hessian of the probit log-likelihood.
        let (mut g, mut h) = ([0.0; 2], [[0.0; 2]; 2]);
        for &(x, y) in &data {
            let z = b[0] + b[1] * x;
            // d ln L / dz: phi/Phi(z) for an exceedance, -phi/Phi(-z) otherwise; the
            // second derivative is -lambda (z + lambda) in both cases.
            let lambda = if y {
                inverse_mills(z)
            } else {
                -inverse_mills(-z)
            };
            let d2 = -lambda * (z + lambda);
            let xs = [1.0, x];
            for i in 0..2 {
                g[i] += lambda * xs[i];
                for j in 0..2 {
                    h[i][j] += d2 * xs[i] * xs[j];
                }
            }
        }
        let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
        if det.abs() < 1e-300 {
            break;
        }
        // Newton step: -H^-1 g.
        let step = [
            -(h[1][1] * g[0] - h[0][1] * g[1]) / det,
            -(-h[1][0] * g[0] + h[0][0] * g[1]) / det,
        ];
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..40 {
            let trial = [b[0] + t * step[0], b[1] + t * step[1]];
            let trial_ll = log_likelihood(trial, &data);
            if trial_ll >= ll - 1e-12 && trial[1] > 0.0 {
                improved = (trial_ll - ll).abs() > 1e-12 || t == 1.0;
                b = trial;
                ll = trial_ll;
                break;
            }
            t *= 0.5;
        }
        if !improved || (step[0].abs() + step[1].abs()) * t < 1e-10 {
            break;
        }
    }
    Ok(Fragility {
        median: (-b[0] / b[1]).exp(),
        dispersion: 1.0 / b[1],
        log_likelihood: ll,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_cdf_matches_tables() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-15);
        assert!((normal_cdf(1.0) - 0.841_344_746_068_542_9).abs() < 1e-14);
        assert!((normal_cdf(-1.959_963_984_540_054) - 0.025).abs() < 1e-14);
        assert!(ln_cdf(-40.0).is_finite() && ln_cdf(-40.0) < -800.0);
    }

    #[test]
    fn recovers_the_parameters_of_a_synthetic_sample() {
        // 40 intensity levels from 0.3 to 6, 50 outcomes each, drawn from theta = 2,
        // beta = 0.4 with a deterministic generator. With 2000 outcomes the standard
        // errors are about 2 % on theta and 7 % on beta (Fisher information).
        let (theta, beta) = (2.0_f64, 0.4_f64);
        let mut rng = crate::rng::Lcg(12345);
        let mut outcomes = Vec::new();
        for level in 0..40 {
            let a = 0.3 * (6.0_f64 / 0.3).powf(level as f64 / 39.0);
            let p = normal_cdf((a / theta).ln() / beta);
            for _ in 0..50 {
                outcomes.push((a, rng.next_unit() < p));
            }
        }
        let fit = fit_lognormal(&outcomes).unwrap();
        assert!((fit.median / theta - 1.0).abs() < 0.06, "{fit:?}");
        assert!((fit.dispersion / beta - 1.0).abs() < 0.2, "{fit:?}");
        // The fit is the maximum: nudging either parameter lowers the likelihood.
        for (dm, db) in [(1.02, 1.0), (0.98, 1.0), (1.0, 1.05), (1.0, 0.95)] {
            let (m, d) = (fit.median * dm, fit.dispersion * db);
            let b = [-(m.ln()) / d, 1.0 / d];
            let data: Vec<(f64, bool)> = outcomes.iter().map(|&(a, y)| (a.ln(), y)).collect();
            assert!(log_likelihood(b, &data) < fit.log_likelihood);
        }
    }

    #[test]
    fn refuses_what_has_no_finite_fit() {
        let all_no: Vec<(f64, bool)> = (1..5).map(|i| (i as f64, false)).collect();
        assert!(matches!(
            fit_lognormal(&all_no),
            Err(FragilityError::Separated {
                exceeded: 0,
                runs: 4
            })
        ));
        let separated = [(1.0, false), (2.0, false), (3.0, true), (4.0, true)];
        assert!(matches!(
            fit_lognormal(&separated),
            Err(FragilityError::Separated { .. })
        ));
        assert_eq!(
            fit_lognormal(&[(1.0, true), (1.0, false)]),
            Err(FragilityError::TooFewLevels)
        );
        let overlapping = [(1.0, false), (2.0, true), (3.0, false), (4.0, true)];
        let fit = fit_lognormal(&overlapping).unwrap();
        assert!(fit.median > 1.0 && fit.median < 4.0, "{fit:?}");
    }
}
