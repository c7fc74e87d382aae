//! One-class SVM (linfa-svm, nu-SVM, RBF kernel). The kernel matrix is dense, so the
//! training set is capped by a seeded sample.

use linfa::DatasetBase;
use linfa::dataset::Pr;
use linfa::traits::Fit;
use linfa_svm::Svm;
use ndarray::{Array1, ArrayView1};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_xoshiro::Xoshiro256Plus;
use serde::{Deserialize, Serialize};

use super::detector::{Detector, FitError, Points, Query, TrainSet};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OcsvmParams {
    /// Upper bound on the share of training rows outside the boundary (the paper: 0.1).
    pub nu: f64,
    /// RBF gamma; `None` = 1 / (features · variance of all values), scikit-learn's "scale".
    pub gamma: Option<f64>,
    /// Most training rows the SVM sees.
    pub max_rows: usize,
}

impl Default for OcsvmParams {
    fn default() -> Self {
        OcsvmParams {
            nu: 0.1,
            gamma: None,
            max_rows: 1500,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OcsvmDetector {
    pub gamma: f64,
    pub rows: usize,
    pub svm: Svm<f64, bool>,
    pub threshold: f64,
}

impl OcsvmDetector {
    fn decision(&self, x: &[f64]) -> f64 {
        self.svm.rho - self.svm.weighted_sum(&ArrayView1::from(x))
    }
}

impl Detector for OcsvmDetector {
    type Params = OcsvmParams;
    const NAME: &'static str = "OCSVM";

    fn fit(train: &TrainSet<'_>, p: &OcsvmParams) -> Result<Self, FitError> {
        let n = train.x.len();
        if n < 2 {
            return Err(FitError::TooFew(Self::NAME, n, 2));
        }
        let x = if n > p.max_rows {
            let mut rng = Xoshiro256Plus::seed_from_u64(train.seed ^ 0x5356);
            let mut idx = sample(&mut rng, n, p.max_rows).into_vec();
            idx.sort_unstable();
            let mut s = Points::new(train.x.dim);
            for i in idx {
                s.push(train.x.row(i));
            }
            s
        } else {
            train.x.clone()
        };
        let arr = x.to_array();
        let gamma = p.gamma.unwrap_or_else(|| {
            let var = arr.var(0.0);
            if var > 0.0 {
                1.0 / (arr.ncols() as f64 * var)
            } else {
                1.0
            }
        });
        let targets: Array1<()> = Array1::from_elem(arr.nrows(), ());
        let ds = DatasetBase::new(arr, targets);
        let svm = Svm::<f64, Pr>::params()
            .nu_weight(p.nu)
            .gaussian_kernel(1.0 / gamma)
            .fit(&ds)
            .map_err(|e| FitError::Failed(Self::NAME, e.to_string()))?;
        // Threshold 0 is the SVM's own boundary, until calibrated on held-back rows.
        Ok(OcsvmDetector {
            gamma,
            rows: x.len(),
            svm,
            threshold: 0.0,
        })
    }

    fn score(&self, q: &Query<'_>) -> f64 {
        self.decision(q.x)
    }

    fn training_scores(&self, train: &TrainSet<'_>) -> Vec<f64> {
        (0..train.x.len())
            .map(|i| self.decision(train.x.row(i)))
            .collect()
    }

    fn threshold(&self) -> f64 {
        self.threshold
    }

    fn set_threshold(&mut self, t: f64) {
        self.threshold = t;
    }

    fn explain(&self, score: f64) -> String {
        format!(
            "OCSVM: {score:.3} outside the boundary of {} support vectors (limit {:.3})",
            self.svm.nsupport(),
            self.threshold
        )
    }
}
