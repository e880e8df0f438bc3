//! The rasteriser: triangle setup (snapping, edge functions, the fill rule,
//! interpolation planes) and scanline span walking inside screen bands.

pub mod scan;
pub mod setup;
