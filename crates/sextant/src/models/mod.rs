//! Motion and sensor models, each a small per-pose kernel plus the parameters that
//! define it. The filter calls them over the whole particle set.

pub mod beam;
pub mod motion;

pub use beam::{BeamModelError, BeamModelParams, BeamTable};
pub use motion::{
    BEARING_MIN_TRANS_M, DiffDecomposition, MotionModel, MotionModelError, NoiseScaling,
    OdomAlphas, OdomDeltaParams, OdomStep, SpeedAwareParams, VelocityParams,
    decompose_differential,
};
