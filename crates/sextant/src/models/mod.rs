//! Motion and sensor models, each a small per-pose kernel plus the parameters that
//! define it. The filter calls them over the whole particle set.

pub mod beam;
pub mod beam_skip;
pub mod likelihood_field;
pub mod motion;

pub use beam::{BeamModelError, BeamModelParams, BeamTable};
pub use beam_skip::{BeamSkipParams, BeamSkipReport, skip_beams};
pub use likelihood_field::{
    HitDensity, LikelihoodField, LikelihoodFieldError, LikelihoodFieldParams, OffMap, PosePenalty,
    UnknownEndpoint,
};
pub use motion::{
    BEARING_MIN_TRANS_M, DiffDecomposition, MotionModel, MotionModelError, NoiseScaling,
    OdomAlphas, OdomDeltaParams, OdomStep, SpeedAwareParams, VelocityParams,
    decompose_differential,
};
