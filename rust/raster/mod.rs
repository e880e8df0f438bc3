//! The rasteriser: triangle setup (snapping, edge functions, the fill rule,
//! interpolation planes), scanline span walking inside screen bands, and
//! the coarse depth that drops hidden triangles before they are set up.

pub mod coarse;
pub mod scan;
pub mod setup;
