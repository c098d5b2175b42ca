//! Run-time choice of x86-64-v3 code for the tree builds.
//!
//! The workspace is built for baseline x86-64 and denies `unsafe`. The
//! floods and the passes of the area filters are integer code, but compiled
//! with the x86-64-v3 extensions (BMI1/2 shifts and bit scans that leave
//! the flags alone, AVX2 for the copy and rekey loops) they run faster:
//! MSER+ about 4 %, closing + opening about 8 % (medians of alternated
//! runs, docs/mser.md). Where the CPU has them (checked by `std` once and cached),
//! the work is run through [`pulp`]'s `V3::vectorize`, which compiles the
//! same inlined source with those features enabled. Integer code gives the
//! same results on both paths (a unit test compares them).

/// Which code the builds run: x86-64-v3 where available, baseline otherwise.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arch {
    #[cfg(target_arch = "x86_64")]
    v3: Option<pulp::x86::V3>,
}

impl Arch {
    /// The best code this CPU runs; `baseline` forces the baseline code.
    #[inline]
    pub(crate) fn detect(baseline: bool) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            Self { v3: if baseline { None } else { pulp::x86::V3::try_new() } }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = baseline;
            Self {}
        }
    }

    /// Runs `f`, compiled for x86-64-v3 when the CPU has it. `f` and what
    /// it calls must be `#[inline(always)]` for the features to apply.
    #[inline(always)]
    pub(crate) fn run<R>(self, f: impl FnOnce() -> R) -> R {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = self.v3 {
            return v3.vectorize(f);
        }
        f()
    }
}
