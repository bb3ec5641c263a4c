//! [`GpuContext`]: an adapter's device and queue, and the compute pipelines built on it.

use super::layout::{self, BindingKind, WORKGROUP_SIZE};
use super::vehicle::{ConstantSwitches, GpuProgram};
use super::{gpu_error, GpuOptions};
use crate::batch::ControllerKind;
use crate::error::Result;
use crate::model::Integrator;
use std::sync::{Arc, Mutex, OnceLock};

/// A wgpu device and queue, created by the library ([`GpuContext::new`]) or handed in by
/// the embedding program ([`GpuContext::from_device`]), and the pipelines built on it.
///
/// Share one context (in an [`Arc`]) between batches, tests and benches: each vehicle's
/// WGSL program is compiled once per context, on first use, and each pipeline (one per
/// program, integrator and controller kind) once per context.
pub struct GpuContext {
    shared: Arc<Shared>,
    options: GpuOptions,
}

/// What every context derived with [`GpuContext::with_options`] shares.
struct Shared {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    /// Set by the device-lost callback and the uncaptured-error handler (contexts the
    /// library created only).
    lost: Arc<Mutex<Option<String>>>,
    /// The vehicles' programs compiled so far, by [`GpuProgram::name`].
    programs: Mutex<Vec<(&'static str, Arc<Program>)>>,
    pipelines: Mutex<Vec<(PipelineKey, wgpu::ComputePipeline)>>,
    /// The sweep's reduction program, built on first use.
    reduce: OnceLock<ReduceProgram>,
    /// The self-contained auxiliary programs (row scatter, env evaluation) built so
    /// far, by name.
    aux: Mutex<Vec<(&'static str, ReduceProgram)>>,
}

/// The reduction program's pipeline and bind group layout (`shaders/reduce.wgsl`).
#[derive(Clone)]
pub(crate) struct ReduceProgram {
    pub(crate) pipeline: wgpu::ComputePipeline,
    pub(crate) layout: wgpu::BindGroupLayout,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.shared.info.name)
            .field("backend", &self.shared.info.backend)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

/// The shader module and the layouts every pipeline shares.
struct Program {
    module: wgpu::ShaderModule,
    entry_point: &'static str,
    bind_group_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
}

/// Which compiled variant of the step: the program and the values of its WGSL overrides.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PipelineKey {
    pub program: &'static str,
    pub integrator: Integrator,
    pub controller: ControllerKind,
    /// The batch flies trajectories (`TRAJECTORY`).
    pub trajectory: bool,
    /// The gust process runs (`GUSTS`).
    pub gusts: bool,
    /// Random impulses are drawn (`IMPULSES`).
    pub impulses: bool,
    /// The terms the per-drone constants switch on (`ANISOTROPIC_DRAG`, `FF_DRAG`,
    /// `FF_RATES`).
    pub switches: ConstantSwitches,
}

impl GpuContext {
    /// Finds an adapter and creates a device on it.
    ///
    /// Every backend wgpu was built with is tried (`WGPU_BACKEND=vulkan,gl,…` narrows the
    /// choice); among the adapters that can run the compute shader, a discrete GPU is
    /// preferred over an integrated, virtual or software one (such as Mesa's lavapipe).
    /// `QUADBATCH_ADAPTER=<text>` keeps only adapters whose name contains `<text>`.
    /// The device gets the adapter's own limits (e.g. its largest storage binding).
    ///
    /// Fails with [`Error::Backend`](crate::Error::Backend) (`backend: "gpu"`) naming why
    /// when no usable adapter exists.
    pub fn new() -> Result<Self> {
        Self::with_backends(wgpu::Backends::all().with_env())
    }

    /// Like [`GpuContext::new`], but only tries `backends` (e.g.
    /// [`wgpu::Backends::VULKAN`]); an empty set always fails with "no GPU adapter".
    pub fn with_backends(backends: wgpu::Backends) -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
        desc.backends = backends;
        let filter = std::env::var("QUADBATCH_ADAPTER").ok().map(|s| s.to_lowercase());
        let (adapter, info) = if backends.is_empty() {
            return Err(gpu_error("no GPU adapter: no wgpu backend enabled"));
        } else {
            let instance = wgpu::Instance::new(desc);
            let adapters = pollster::block_on(instance.enumerate_adapters(backends));
            pick_adapter(adapters, filter.as_deref())?
        };
        let required_limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("quadbatch"),
            required_features: wgpu::Features::empty(),
            required_limits,
            memory_hints: wgpu::MemoryHints::Performance,
            ..Default::default()
        }))
        .map_err(|e| {
            gpu_error(format!("adapter `{}` ({:?}) refused to create a device: {e}", info.name, info.backend))
        })?;
        let lost = Arc::new(Mutex::new(None));
        let sink = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut slot) = sink.lock() {
                let detail = if message.is_empty() { String::new() } else { format!(": {message}") };
                slot.get_or_insert(format!("device lost ({reason:?}){detail}"));
            }
        });
        // Errors outside the library's error scopes would otherwise panic (wgpu's default).
        let sink = lost.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert(format!("uncaptured device error: {e}"));
            }
        }));
        Ok(Self::assemble(device, queue, info, lost))
    }

    /// Wraps a device and queue the embedding program already has (shared with a renderer
    /// or a learning framework). `info` is the adapter's [`wgpu::AdapterInfo`]
    /// (`adapter.get_info()`). The device's limits must allow the step's bindings (8
    /// storage buffers, workgroups of 64: `wgpu::Limits::default()` is enough); a device
    /// requested with the adapter's limits can take the largest batches per binding. No
    /// device-lost callback is installed (that one belongs to the embedding program); a
    /// lost device shows up as errors from the next step instead.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: wgpu::AdapterInfo) -> Result<Self> {
        check_limits(&device.limits())
            .map_err(|why| gpu_error(format!("device on `{}` cannot run the step: {why}", info.name)))?;
        Ok(Self::assemble(device, queue, info, Arc::new(Mutex::new(None))))
    }

    fn assemble(
        device: wgpu::Device,
        queue: wgpu::Queue,
        info: wgpu::AdapterInfo,
        lost: Arc<Mutex<Option<String>>>,
    ) -> Self {
        let limits = device.limits();
        let shared = Shared {
            device,
            queue,
            info,
            limits,
            lost,
            programs: Mutex::new(Vec::new()),
            pipelines: Mutex::new(Vec::new()),
            reduce: OnceLock::new(),
            aux: Mutex::new(Vec::new()),
        };
        GpuContext { shared: Arc::new(shared), options: GpuOptions::default() }
    }

    /// The same device, queue and compiled pipelines with other [`GpuOptions`] (e.g. a
    /// lower storage-binding limit to exercise the batch split in a test).
    pub fn with_options(&self, options: GpuOptions) -> GpuContext {
        GpuContext { shared: self.shared.clone(), options }
    }

    /// The options batches on this context are laid out with.
    pub fn options(&self) -> GpuOptions {
        self.options
    }

    /// Runs `f` inside validation, internal and out-of-memory error scopes; any error
    /// caught, or a lost device, becomes an [`Error::Backend`](crate::Error::Backend)
    /// that says what was being done (`what`) and names the error.
    pub(crate) fn scoped<T>(&self, what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
        if let Some(lost) = self.lost_reason() {
            return Err(gpu_error(format!("{what}: {lost}")));
        }
        let device = &self.shared.device;
        let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = f();
        let caught = [validation.pop(), internal.pop(), oom.pop()].into_iter().filter_map(pollster::block_on).next();
        let lost = self.lost_reason();
        match (caught, lost) {
            (Some(e), lost) => {
                Err(gpu_error(format!("{what}: {e}{}", lost.map(|l| format!(" ({l})")).unwrap_or_default())))
            }
            (None, Some(lost)) => Err(gpu_error(format!("{what}: {lost}"))),
            (None, None) => result,
        }
    }

    /// The device.
    pub fn device(&self) -> &wgpu::Device {
        &self.shared.device
    }

    /// The queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.shared.queue
    }

    /// The adapter's description (name, backend, device type, driver).
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.shared.info
    }

    /// A one-line description, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub fn adapter_name(&self) -> String {
        let info = &self.shared.info;
        format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
    }

    /// The device's limits.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.shared.limits
    }

    /// Blocks until the device has finished all submitted work (e.g. after
    /// [`Sim::step_on_device`](crate::Sim::step_on_device), to time it).
    pub fn wait(&self) -> Result<()> {
        self.shared.device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| {
            let lost = self.lost_reason().map(|l| format!(" ({l})")).unwrap_or_default();
            gpu_error(format!("waiting for the device failed: {e}{lost}"))
        })
    }

    /// Why the device was lost, if the device-lost callback fired.
    pub(crate) fn lost_reason(&self) -> Option<String> {
        self.shared.lost.lock().ok().and_then(|l| l.clone())
    }

    /// The shader module and layouts of `program`, built on first use.
    fn program(&self, program: &GpuProgram) -> Result<Arc<Program>> {
        let mut cache = self.shared.programs.lock().map_err(|_| gpu_error("program cache poisoned by a panic"))?;
        if let Some((_, p)) = cache.iter().find(|(name, _)| *name == program.name) {
            return Ok(p.clone());
        }
        let bindings = program.bindings();
        let storage = bindings.iter().filter(|b| b.2 != BindingKind::Uniform).count() as u32;
        if storage > MAX_STORAGE_BUFFERS {
            return Err(gpu_error(format!(
                "the {} program binds {storage} storage buffers, more than the {MAX_STORAGE_BUFFERS} a context asks for",
                program.name
            )));
        }
        let device = &self.shared.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("quadbatch step"),
            source: wgpu::ShaderSource::Wgsl(program.source.into()),
        });
        let entries = layout_entries(&bindings, layout::STEP_UNIFORMS_BYTES);
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("quadbatch step"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("quadbatch step"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(format!(
                "the {} WGSL program does not compile on `{}`: {e}",
                program.name, self.shared.info.name
            )));
        }
        let compiled =
            Arc::new(Program { module, bind_group_layout, pipeline_layout, entry_point: program.entry_point });
        cache.push((program.name, compiled.clone()));
        Ok(compiled)
    }

    /// The bind group layout of `program`'s step (see `shaders/README.md`).
    pub(crate) fn bind_group_layout(&self, program: GpuProgram) -> Result<wgpu::BindGroupLayout> {
        Ok(self.program(&program)?.bind_group_layout.clone())
    }

    /// The sweep's reduction pipeline and its bind group layout
    /// ([`layout::REDUCE_BINDINGS`]), compiled on first use.
    pub(crate) fn reduce_program(&self) -> Result<ReduceProgram> {
        if let Some(p) = self.shared.reduce.get() {
            return Ok(p.clone());
        }
        let device = &self.shared.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("quadbatch reduce"),
            source: wgpu::ShaderSource::Wgsl(super::shader::REDUCE_PROGRAM.into()),
        });
        let entries = layout_entries(&layout::REDUCE_BINDINGS, layout::REDUCE_UNIFORMS_BYTES);
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("quadbatch reduce"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("quadbatch reduce"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("quadbatch reduce"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(layout::REDUCE_ENTRY_POINT),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(format!(
                "the reduction WGSL program does not build on `{}`: {e}",
                self.shared.info.name
            )));
        }
        Ok(self.shared.reduce.get_or_init(|| ReduceProgram { pipeline, layout: bind_group_layout }).clone())
    }

    /// A self-contained program's pipeline and bind group layout (one group, `bindings`,
    /// the uniform `uniform_bytes` long), compiled on first use and cached by `name`.
    pub(crate) fn aux_program(
        &self,
        name: &'static str,
        source: &str,
        entry_point: &str,
        bindings: &[layout::Binding],
        uniform_bytes: usize,
    ) -> Result<ReduceProgram> {
        let mut cache = self.shared.aux.lock().map_err(|_| gpu_error("program cache poisoned by a panic"))?;
        if let Some((_, p)) = cache.iter().find(|(n, _)| *n == name) {
            return Ok(p.clone());
        }
        let device = &self.shared.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entries = layout_entries(bindings, uniform_bytes);
        let bind_group_layout =
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(name), entries: &entries });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(entry_point),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(format!(
                "the {name} WGSL program does not build on `{}`: {e}",
                self.shared.info.name
            )));
        }
        let program = ReduceProgram { pipeline, layout: bind_group_layout };
        cache.push((name, program.clone()));
        Ok(program)
    }

    /// The compute pipeline of `program` for `key` (whose controller code is
    /// `controller`), compiled on first use.
    pub(crate) fn pipeline(
        &self,
        program: &GpuProgram,
        key: PipelineKey,
        controller: u32,
    ) -> Result<wgpu::ComputePipeline> {
        let mut cache = self.shared.pipelines.lock().map_err(|_| gpu_error("pipeline cache poisoned by a panic"))?;
        if let Some((_, p)) = cache.iter().find(|(k, _)| *k == key) {
            return Ok(p.clone());
        }
        let program = self.program(program)?;
        let constants = [
            (layout::INTEGRATOR_OVERRIDE, layout::integrator_code(key.integrator) as f64),
            (layout::CONTROLLER_OVERRIDE, controller as f64),
            (layout::TRAJECTORY_OVERRIDE, key.trajectory as u32 as f64),
            (layout::GUSTS_OVERRIDE, key.gusts as u32 as f64),
            (layout::IMPULSES_OVERRIDE, key.impulses as u32 as f64),
            (layout::ANISOTROPIC_DRAG_OVERRIDE, key.switches.anisotropic_drag as u32 as f64),
            (layout::FF_DRAG_OVERRIDE, key.switches.ff_drag as u32 as f64),
            (layout::FF_RATES_OVERRIDE, key.switches.ff_rates as u32 as f64),
        ];
        let scope = self.shared.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = self.shared.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("quadbatch step"),
            layout: Some(&program.pipeline_layout),
            module: &program.module,
            entry_point: Some(program.entry_point),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(gpu_error(format!("building the {key:?} pipeline on `{}` failed: {e}", self.shared.info.name)));
        }
        cache.push((key, pipeline.clone()));
        Ok(pipeline)
    }
}

/// Storage buffers a vehicle's step may bind: the WebGPU default limit per shader stage,
/// so that a device requested with `wgpu::Limits::default()` runs every program.
pub const MAX_STORAGE_BUFFERS: u32 = 8;

/// Why `limits` cannot run the step, if they cannot.
fn check_limits(limits: &wgpu::Limits) -> std::result::Result<(), String> {
    let storage = MAX_STORAGE_BUFFERS;
    if limits.max_storage_buffers_per_shader_stage < storage {
        return Err(format!(
            "{} storage buffers per shader stage, the step binds {storage}",
            limits.max_storage_buffers_per_shader_stage
        ));
    }
    if limits.max_compute_workgroup_size_x < WORKGROUP_SIZE
        || limits.max_compute_invocations_per_workgroup < WORKGROUP_SIZE
    {
        return Err(format!(
            "workgroups of at most {} invocations, the step uses {WORKGROUP_SIZE}",
            limits.max_compute_invocations_per_workgroup.min(limits.max_compute_workgroup_size_x)
        ));
    }
    if limits.max_compute_workgroups_per_dimension == 0 {
        return Err("no compute dispatches".into());
    }
    Ok(())
}

/// Ranks the adapters (discrete GPU first, software last) and keeps the best usable one.
fn pick_adapter(adapters: Vec<wgpu::Adapter>, filter: Option<&str>) -> Result<(wgpu::Adapter, wgpu::AdapterInfo)> {
    let mut rejected = Vec::new();
    let mut usable = Vec::new();
    for adapter in adapters {
        let info = adapter.get_info();
        let why_not = if filter.is_some_and(|f| !info.name.to_lowercase().contains(f)) {
            Some("does not match QUADBATCH_ADAPTER".to_string())
        } else if !adapter.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS) {
            Some("no compute shaders".to_string())
        } else {
            check_limits(&adapter.limits()).err()
        };
        match why_not {
            Some(why) => rejected.push(format!("`{}` ({:?}): {why}", info.name, info.backend)),
            None => usable.push((adapter, info)),
        }
    }
    let rank = |info: &wgpu::AdapterInfo| {
        let kind = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let api = if info.backend == wgpu::Backend::Gl { 1 } else { 0 };
        (kind, api)
    };
    usable.sort_by_key(|(_, info)| rank(info));
    match usable.into_iter().next() {
        Some(found) => Ok(found),
        None if rejected.is_empty() => Err(gpu_error("no GPU adapter: wgpu found none (is a Vulkan, Metal, DX12 or GL driver installed? Mesa's lavapipe runs on the CPU)")),
        None => Err(gpu_error(format!("no usable GPU adapter: {}", rejected.join("; ")))),
    }
}

/// The bind group layout entries of a program's binding table ([`layout::Binding`]s,
/// as in [`GpuProgram::bindings`]), for the compute stage; the uniform binding is
/// `uniform_bytes` long.
fn layout_entries(table: &[layout::Binding], uniform_bytes: usize) -> Vec<wgpu::BindGroupLayoutEntry> {
    table
        .iter()
        .map(|&(binding, _, kind)| {
            let (ty, min_binding_size) = match kind {
                BindingKind::Uniform => (wgpu::BufferBindingType::Uniform, wgpu::BufferSize::new(uniform_bytes as u64)),
                BindingKind::StorageRead => (wgpu::BufferBindingType::Storage { read_only: true }, None),
                BindingKind::StorageReadWrite => (wgpu::BufferBindingType::Storage { read_only: false }, None),
            };
            wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size },
                count: None,
            }
        })
        .collect()
}
