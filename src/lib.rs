//! penumbra: the soft shadow volume algorithm of Assarsson & Akenine-Möller,
//! "A Geometry-based Soft Shadow Volume Algorithm using Graphics Hardware" (SIGGRAPH 2003),
//! on a tiled, rayon-parallel CPU software rasterizer, with an obvhs ray tracer as ground truth.
//!
//! The pipeline (see [`pipeline::render`]) reads like the paper:
//! scene → [`raster`] (depth) → [`shading`] (diffuse + specular from the light centre) →
//! [`silhouette`] (edges seen from the light centre) → [`pass1`] (hard shadow quads, §3.2.1) →
//! [`pass2`] (penumbra wedges, §3.1 and §3.2.2, with [`coverage`]) → [`resolve`] (Figure 3) →
//! [`emitters`] (the visible lights drawn as emissive geometry) → image.

// `!(x > 0.0)` is used on purpose throughout: it also rejects NaN, which `x <= 0.0` would not.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod coverage;
pub mod dc;
pub mod emitters;
pub mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod metrics;
pub mod output;
pub mod pass1;
pub mod pass2;
pub mod pipeline;
/// The whole-render memory and time estimate (part of the frame's plan: [`pipeline::budget`]).
pub use pipeline::budget;
pub mod raster;
pub mod reference;
pub mod report;
pub mod resolve;
pub mod scene;
pub mod shading;
pub mod shadowmap;
pub mod silhouette;
#[cfg(feature = "viewer")]
pub mod viewer;
pub mod visibility;
pub mod volumes;

pub use error::{Error, Result};
pub use pipeline::{Frame, FrameParams, Method, MethodSpec, Plan, RenderOptions, Renderer, Stats, plan, render};
pub use scene::Scene;
