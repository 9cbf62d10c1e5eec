//! Validation of a parsed model file, field by field, into the runnable [`Model`]: every
//! check names the field at fault, and the checks run in file order so that the first
//! problem of a file is the one reported.

use std::fmt;
use std::path::Path;

use tire_dsp::{FEATURE_NAMES, FEATURE_UNITS};

use super::{
    FORMAT_NAME, FORMAT_VERSION, HIDDEN_ACTIVATION, INPUTS_ABSOLUTE, INPUTS_RELATIVE, LayerSpec,
    Model, ModelError, ModelFile, ModelReference, OUTPUT_ACTIVATION, Problem, RELATIVE_UNITS,
    Result,
};
use crate::calibration::CalibrationPrior;
use crate::network::{
    ConfidenceError, ConfidenceModel, FeatureBounds, HIDDEN, INPUTS, Network, ReferenceSource,
    SurfaceClass, Weights,
};

struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn err(&self, field: impl fmt::Display, problem: Problem) -> ModelError {
        ModelError::Invalid {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            problem,
        }
    }

    fn finite(&self, field: impl fmt::Display, v: f32) -> Result<f32> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, Problem::NonFinite))
        }
    }

    fn finite64(&self, field: impl fmt::Display, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, Problem::NonFinite))
        }
    }

    fn len(&self, field: impl fmt::Display, expected: usize, found: usize) -> Result<()> {
        if expected == found {
            Ok(())
        } else {
            Err(self.err(field, Problem::Length { expected, found }))
        }
    }

    fn array<const N: usize>(&self, field: &str, v: &[f32]) -> Result<[f32; N]> {
        self.len(field, N, v.len())?;
        let mut out = [0.0; N];
        for (i, (o, x)) in out.iter_mut().zip(v).enumerate() {
            *o = self.finite(format_args!("{field}[{i}]"), *x)?;
        }
        Ok(out)
    }

    fn layer(
        &self,
        index: usize,
        layer: &LayerSpec,
        inputs: usize,
        outputs: usize,
        activation: &'static str,
    ) -> Result<()> {
        let at = |f: &str| format!("layers[{index}].{f}");
        for (field, expected, found) in [
            ("inputs", inputs, layer.inputs),
            ("outputs", outputs, layer.outputs),
        ] {
            if found != expected {
                return Err(self.err(at(field), Problem::Dimension { expected, found }));
            }
        }
        if layer.activation != activation {
            return Err(self.err(
                at("activation"),
                Problem::Activation {
                    expected: activation,
                    found: layer.activation.clone(),
                },
            ));
        }
        self.len(at("weights"), outputs, layer.weights.len())?;
        for (j, row) in layer.weights.iter().enumerate() {
            self.len(at(&format!("weights[{j}]")), inputs, row.len())?;
            for (i, w) in row.iter().enumerate() {
                self.finite(at(&format!("weights[{j}][{i}]")), *w)?;
            }
        }
        self.len(at("biases"), outputs, layer.biases.len())?;
        for (j, b) in layer.biases.iter().enumerate() {
            self.finite(at(&format!("biases[{j}]")), *b)?;
        }
        Ok(())
    }
}

impl ModelFile {
    /// Validates every field and builds the runnable [`Model`]. `path` only labels errors.
    pub fn validate(&self, path: &Path) -> Result<Model> {
        let c = Checker { path };
        let relative = self.check_format(&c)?;
        let bounds = self.bounds(&c, relative)?;
        let weights = self.weights(&c)?;
        let confidence = self.confidence_model(&c)?;
        self.check_provenance(&c)?;
        // Every check above mirrors one in `Network::new`, so this cannot fail; map it
        // anyway rather than unwrap.
        let network = Network::new(weights, bounds, confidence)
            .map_err(|_| c.err("layers", Problem::NonFinite))?;
        let (network, reference) = self.reference(&c, relative, network)?;

        let classes = &self.confidence.classes;
        let mut order: Vec<usize> = (0..classes.len()).collect();
        order.sort_by(|a, b| classes[*a].mu.total_cmp(&classes[*b].mu));
        Ok(Model {
            network,
            surfaces: order.iter().map(|k| classes[*k].surface.clone()).collect(),
            class_counts: order.iter().map(|k| classes[*k].count).collect(),
            provenance: self.provenance.clone(),
            reference,
        })
    }

    /// `format`, `format_version` and `inputs`; whether the model reads relative features.
    fn check_format(&self, c: &Checker<'_>) -> Result<bool> {
        if self.format != FORMAT_NAME {
            return Err(c.err(
                "format",
                Problem::Format {
                    found: self.format.clone(),
                },
            ));
        }
        if !(self.format_version == 1 || self.format_version == FORMAT_VERSION) {
            return Err(c.err(
                "format_version",
                Problem::Version {
                    found: self.format_version,
                },
            ));
        }
        match (self.format_version, self.inputs.as_deref()) {
            (1, None) | (FORMAT_VERSION, Some(INPUTS_ABSOLUTE)) => Ok(false),
            (FORMAT_VERSION, Some(INPUTS_RELATIVE)) => Ok(true),
            (_, found) => Err(c.err(
                "inputs",
                Problem::Inputs {
                    found: found.unwrap_or("(absent)").to_owned(),
                },
            )),
        }
    }

    /// `features`: names and units in input order, finite bounds with `min < max`.
    fn bounds(&self, c: &Checker<'_>, relative: bool) -> Result<FeatureBounds> {
        let units = if relative {
            RELATIVE_UNITS
        } else {
            FEATURE_UNITS
        };
        c.len("features", INPUTS, self.features.len())?;
        let mut bounds = FeatureBounds {
            min: [0.0; INPUTS],
            max: [0.0; INPUTS],
        };
        for (i, f) in self.features.iter().enumerate() {
            for (field, expected, found) in [
                ("name", FEATURE_NAMES[i], &f.name),
                ("unit", units[i], &f.unit),
            ] {
                if *found != expected {
                    return Err(c.err(
                        format_args!("features[{i}].{field}"),
                        Problem::Name {
                            expected,
                            found: found.clone(),
                        },
                    ));
                }
            }
            let min = c.finite(format_args!("features[{i}].min"), f.min)?;
            let max = c.finite(format_args!("features[{i}].max"), f.max)?;
            if min >= max {
                return Err(c.err(format_args!("features[{i}]"), Problem::Bounds { min, max }));
            }
            bounds.min[i] = min;
            bounds.max[i] = max;
        }
        Ok(bounds)
    }

    /// `layers`: a tanh hidden layer of [`HIDDEN`] neurons and one sigmoid output.
    fn weights(&self, c: &Checker<'_>) -> Result<Weights> {
        c.len("layers", 2, self.layers.len())?;
        c.layer(0, &self.layers[0], INPUTS, HIDDEN, HIDDEN_ACTIVATION)?;
        c.layer(1, &self.layers[1], HIDDEN, 1, OUTPUT_ACTIVATION)?;
        let mut weights = Weights::default();
        for j in 0..HIDDEN {
            weights.hidden_weights[j].copy_from_slice(&self.layers[0].weights[j]);
        }
        weights
            .hidden_biases
            .copy_from_slice(&self.layers[0].biases);
        weights
            .output_weights
            .copy_from_slice(&self.layers[1].weights[0]);
        weights.output_bias = self.layers[1].biases[0];
        Ok(weights)
    }

    /// `confidence`: the free distance and every surface class.
    fn confidence_model(&self, c: &Checker<'_>) -> Result<ConfidenceModel> {
        let conf = &self.confidence;
        let free = c.finite("confidence.free_distance", conf.free_distance)?;
        if free <= 0.0 {
            return Err(c.err(
                "confidence.free_distance",
                Problem::Range {
                    value: free,
                    range: "(0, ∞)",
                },
            ));
        }
        if conf.classes.is_empty() || conf.classes.len() > crate::MAX_CLASSES {
            return Err(c.err(
                "confidence.classes",
                Problem::Confidence(ConfidenceError::ClassCount {
                    found: conf.classes.len(),
                }),
            ));
        }
        let mut classes = Vec::with_capacity(conf.classes.len());
        for (k, cls) in conf.classes.iter().enumerate() {
            let at = |f: &str| format!("confidence.classes[{k}].{f}");
            let mu = c.finite(at("mu"), cls.mu)?;
            if !(mu > 0.0 && mu < 1.0) {
                return Err(c.err(
                    at("mu"),
                    Problem::Range {
                        value: mu,
                        range: "(0, 1)",
                    },
                ));
            }
            let centroid = c.array::<INPUTS>(&at("centroid"), &cls.centroid)?;
            let spread = c.array::<INPUTS>(&at("spread"), &cls.spread)?;
            for (i, s) in spread.iter().enumerate() {
                if *s < crate::MIN_SPREAD {
                    return Err(c.err(
                        at(&format!("spread[{i}]")),
                        Problem::Range {
                            value: *s,
                            range: "[0.001, ∞)",
                        },
                    ));
                }
            }
            classes.push(SurfaceClass {
                mu,
                centroid,
                spread,
            });
        }
        ConfidenceModel::new(&classes, free)
            .map_err(|e| c.err("confidence.classes", Problem::Confidence(e)))
    }

    /// `provenance`: the split adds up and the recorded losses and metrics are finite.
    fn check_provenance(&self, c: &Checker<'_>) -> Result<()> {
        let p = &self.provenance;
        c.len("provenance.split", p.dataset_size, p.split.iter().sum())?;
        c.finite64("provenance.final_train_loss", p.final_train_loss)?;
        c.finite64("provenance.final_validation_loss", p.final_validation_loss)?;
        c.finite64("provenance.test_metrics.rmse", p.test_metrics.rmse)?;
        c.finite64("provenance.test_metrics.r2", p.test_metrics.r2)?;
        c.finite64("provenance.test_metrics.accuracy", p.test_metrics.accuracy)?;
        Ok(())
    }

    /// `reference`: present exactly for a relative model, with a valid prior and default
    /// calibration, which then becomes the network's reference.
    fn reference(
        &self,
        c: &Checker<'_>,
        relative: bool,
        network: Network,
    ) -> Result<(Network, Option<ModelReference>)> {
        match (&self.reference, relative) {
            (None, false) => Ok((network, None)),
            (Some(_), false) => Err(c.err(
                "reference",
                Problem::Reference("an absolute model takes no reference section"),
            )),
            (None, true) => Err(c.err(
                "reference",
                Problem::Reference(
                    "a reference-relative model needs its prior and default calibration",
                ),
            )),
            (Some(r), true) => {
                let prior = CalibrationPrior::from(&r.prior);
                if !prior.is_valid() {
                    return Err(c.err(
                        "reference.prior",
                        Problem::Reference("non-finite values or unordered ranges"),
                    ));
                }
                let default_calibration = r.default_calibration.validate(c.path).map_err(|e| {
                    c.err(
                        format_args!("reference.default_calibration.{}", e.field().unwrap_or("")),
                        Problem::Calibration(e.to_string()),
                    )
                })?;
                let network = network.with_reference(
                    default_calibration.calibration,
                    ReferenceSource::ModelDefault,
                );
                Ok((
                    network,
                    Some(ModelReference {
                        prior,
                        default_calibration,
                    }),
                ))
            }
        }
    }
}
