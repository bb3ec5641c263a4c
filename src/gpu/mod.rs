//! The GPU backend: WGSL compute shaders run through wgpu (stub: filled in by the GPU
//! backend work).

use crate::error::{Error, Result};
use crate::sim::Batch;
use std::sync::Arc;

/// A wgpu device and queue, created by the library or handed in by the embedding program.
#[derive(Debug)]
pub struct GpuContext {
    _private: (),
}

impl GpuContext {
    /// Finds an adapter and creates a device.
    pub fn new() -> Result<Self> {
        Err(Error::Backend { backend: "gpu".into(), message: "GPU backend not implemented yet".into() })
    }
}

/// Device-resident copy of a batch and the pipelines that advance it.
#[derive(Debug)]
pub struct GpuBackend {
    _context: Arc<GpuContext>,
}

impl GpuBackend {
    /// Creates buffers and pipelines for `batch` on `context`.
    pub fn new(context: Arc<GpuContext>, _batch: &Batch) -> Result<Self> {
        Ok(GpuBackend { _context: context })
    }

    /// Name of the adapter.
    pub fn adapter_name(&self) -> String {
        String::new()
    }

    /// Advances `batch` by `steps` on the device; reads results back into `batch` if
    /// `readback`.
    pub fn advance(&mut self, _batch: &mut Batch, _steps: u32, _readback: bool) -> Result<()> {
        Err(Error::Backend { backend: "gpu".into(), message: "not implemented".into() })
    }

    /// Copies device state, metrics and status into `batch`.
    pub fn read_back(&mut self, _batch: &mut Batch) -> Result<()> {
        Ok(())
    }
}
