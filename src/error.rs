//! Errors of the library and the command, typed so that the command can map
//! bad input to exit code 2 and failures at run time to exit code 1.

use std::path::PathBuf;

/// Every error failmode reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: an unknown name, a bad value, a malformed file. Exit code 2.
    #[error("{0}")]
    Input(String),
    /// A file that could not be read or written. Exit code 2 (the user's path).
    #[error("{path}: {source}")]
    Io {
        /// The file at fault.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A failure while computing. Exit code 1.
    #[error("{0}")]
    Runtime(String),
    /// A GPU failure a caller can act on (retry smaller, fall back to the
    /// CPU) by its kind instead of its message. Exit code 1.
    #[error(transparent)]
    Gpu(#[from] GpuError),
}

/// What went wrong on the GPU, by kind.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// A buffer of a job does not fit the adapter's per-buffer limit: retry
    /// with smaller populations, or on the CPU.
    #[error(
        "{job}: needs {} MiB of device memory in all; its {buffer} buffer alone is {} MiB, over \
         this adapter's limit of {} MiB per storage buffer; use smaller populations or --backend cpu",
        mib(*total), mib(*need), mib(*limit)
    )]
    DeviceMemory {
        /// The job refused, e.g. `GPU sampler phase`.
        job: String,
        /// The buffer over the limit.
        buffer: &'static str,
        /// Its bytes.
        need: u64,
        /// The adapter's limit per storage buffer, bytes.
        limit: u64,
        /// Device bytes of the whole job.
        total: u64,
    },
    /// The system has no GPU kernels (`--backend gpu` refuses it).
    #[error(
        "--backend gpu: no GPU kernels for {system} (its registry entry declares none); use \
         --backend cpu or auto"
    )]
    NoKernels {
        /// The system's name.
        system: String,
    },
    /// The driver bounds the loop iterations of one shader invocation
    /// (llvmpipe: 65535) and the kernel needs more, even split as far as
    /// it goes: a hardware GPU or the CPU can run it.
    #[error(
        "GPU: {kernel} needs {} loop iterations per invocation, over the {limit} the driver of \
         {adapter} runs before it silently cuts loops short; use a hardware GPU or --backend cpu",
        need.map_or("more".to_string(), |n| format!("about {n}"))
    )]
    LoopBound {
        /// The kernel, with what it was run on.
        kernel: String,
        /// The adapter's name.
        adapter: String,
        /// Iterations the kernel needs, where known.
        need: Option<u64>,
        /// The driver's bound.
        limit: u64,
    },
    /// More invocations than the adapter's dispatch grid holds.
    #[error("GPU: {what}: {count} invocations exceed the adapter's dispatch grid ({limit})")]
    Grid {
        /// What was dispatched.
        what: String,
        /// Invocations asked for.
        count: u64,
        /// The largest grid, in the unit of `count`.
        limit: u64,
    },
    /// The device failed (lost, a failed read-back).
    #[error("GPU: {0}")]
    Device(String),
}

/// Bytes as MiB with one decimal, as messages print them.
pub fn mib(b: u64) -> String {
    format!("{:.1}", b as f64 / (1024.0 * 1024.0))
}

impl Error {
    /// Shorthand for [`Error::Input`].
    pub fn input(msg: impl Into<String>) -> Error {
        Error::Input(msg.into())
    }
    /// Shorthand for [`Error::Runtime`].
    pub fn runtime(msg: impl Into<String>) -> Error {
        Error::Runtime(msg.into())
    }
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// The process exit code for this error: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Io { .. } => 2,
            Error::Runtime(_) | Error::Gpu(_) => 1,
        }
    }
}

/// Result with failmode's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
