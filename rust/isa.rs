//! The instruction sets that the vertex stage, triangle setup, the span
//! loop, the coarse depth's update and the shading floor are compiled for,
//! chosen once at run time. The lanes code
//! (lanes.rs) fuses nothing, so every one draws the same image bit for bit.

/// An instruction set the hot loops are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// What the build targets: SSE2 for a plain x86-64 build.
    Baseline,
    /// AVX2, chosen at run time where the CPU has it (x86-64 only).
    Avx2,
}

impl Isa {
    /// The best the CPU runs, unless the environment variable `RASTER_SIMD`
    /// is `baseline` (for benchmarks and tests of the dispatch). Read once.
    pub fn detect() -> Isa {
        static ISA: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *ISA.get_or_init(|| if std::env::var("RASTER_SIMD").is_ok_and(|v| v == "baseline") { Isa::Baseline } else { Isa::best() })
    }

    /// The best instruction set this CPU runs.
    #[cfg(target_arch = "x86_64")]
    fn best() -> Isa {
        if std::arch::is_x86_feature_detected!("avx2") {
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
/// "avx2")`) where `$isa` is `Isa::Avx2`, `$baseline` otherwise: the one
/// place the unsafe call into AVX2 code is made.
macro_rules! on_isa {
    ($isa:expr, $avx2:expr, $baseline:expr) => {
        match $isa {
            // SAFETY: Isa::Avx2 is only detected where the CPU has AVX2.
            #[cfg(target_arch = "x86_64")]
            $crate::isa::Isa::Avx2 => unsafe { $avx2 },
            _ => $baseline,
        }
    };
}
pub(crate) use on_isa;
