//! The instruction sets that the vertex stage, triangle setup, the span
//! loop, the coarse depth's update and the shading floor are compiled for,
//! chosen once at run time. The lanes code
//! (lanes.rs) fuses nothing, so every one draws the same image bit for bit.

/// An instruction set the hot loops are compiled for.
/// Ordered: each set includes those before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// What the build targets: SSE2 for a plain x86-64 build.
    Baseline,
    /// AVX2, chosen at run time where the CPU has it (x86-64 only).
    Avx2,
    /// AVX2, with the span loops of the shaders lit per pixel (and the
    /// shading floor) compiled for AVX-512 F, VL, BW and DQ: still eight
    /// lanes of 256 bits, but 32 vector registers where AVX2 has 16. With
    /// it the spheres' Phong frames took 0.93x to 0.98x their AVX2 time;
    /// with every loop compiled so, Gouraud's frames took up to 1.15x theirs
    /// (the walk's lane masks went through mask registers bit by bit), so
    /// the rest stays AVX2 (docs/profile.md, thirty-second round).
    Avx512,
}

impl Isa {
    /// The best the CPU runs, unless the environment variable `RASTER_SIMD`
    /// is `baseline` or `avx2` (no higher: for benchmarks and tests of the
    /// dispatch). Read once.
    pub fn detect() -> Isa {
        static ISA: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *ISA.get_or_init(|| match std::env::var("RASTER_SIMD").as_deref() {
            Ok("baseline") => Isa::Baseline,
            Ok("avx2") => Isa::Avx2.supported(),
            _ => Isa::Avx512.supported(),
        })
    }

    /// `self`, or the best set the CPU runs where it lacks `self`: what
    /// `on_isa!` runs, so that its unsafe calls are sound whatever `Isa` a
    /// caller names (a `RenderSettings::isa`, an argument of `vertex`'s).
    pub fn supported(self) -> Isa {
        static BEST: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        self.min(*BEST.get_or_init(Isa::best))
    }

    /// The best instruction set this CPU runs.
    #[cfg(target_arch = "x86_64")]
    fn best() -> Isa {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx2") && has!("avx512f") && has!("avx512vl") && has!("avx512bw") && has!("avx512dq") {
            Isa::Avx512
        } else if has!("avx2") {
            Isa::Avx2
        } else {
            Isa::Baseline
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    fn best() -> Isa {
        Isa::Baseline
    }
}

/// `$avx2` (a call of a function compiled with `target_feature(enable =
/// "avx2")`) where `$isa`, lowered to what the CPU runs (`Isa::supported`),
/// is `Isa::Avx2` or `Isa::Avx512`, `$baseline` otherwise; given a first
/// call `$avx512` (of one compiled with
/// `enable = "avx2,avx512f,avx512vl,avx512bw,avx512dq"`), that one where
/// it is `Isa::Avx512`. The one
/// place the unsafe call into AVX2 and AVX-512 code is made.
macro_rules! on_isa {
    ($isa:expr, $avx2:expr, $baseline:expr) => {
        match $isa.supported() {
            // SAFETY: `supported` is Isa::Avx2 or Isa::Avx512 only where the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            $crate::isa::Isa::Avx2 | $crate::isa::Isa::Avx512 => unsafe { $avx2 },
            _ => $baseline,
        }
    };
    ($isa:expr, $avx512:expr, $avx2:expr, $baseline:expr) => {
        match $isa.supported() {
            // SAFETY: `supported` is Isa::Avx512 only where the CPU has AVX2 and those four AVX-512 sets.
            #[cfg(target_arch = "x86_64")]
            $crate::isa::Isa::Avx512 => unsafe { $avx512 },
            // SAFETY: `supported` is Isa::Avx2 only where the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            $crate::isa::Isa::Avx2 => unsafe { $avx2 },
            _ => $baseline,
        }
    };
}
pub(crate) use on_isa;
