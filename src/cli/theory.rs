//! `sweep theory`: the hydrodynamic base state and convection threshold of a scene or a sweep.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use serde::Serialize;

use crate::config::SceneFile;
use crate::observe::RowAverage;
use crate::theory::{
    compare, threshold, BaseModel, Layer, Lid, Method, Options, Resolution, Threshold, Transport,
    TransportModel, DEFAULT_CUT,
};

/// Granular hydrodynamics beside the simulations.
///
/// Dilute and Enskog Navier-Stokes, Khain & Meerson's model; equations and sources in
/// docs/THEORY.md.
#[derive(Args, Debug)]
pub struct TheoryArgs {
    #[command(subcommand)]
    pub command: TheoryCommand,
}

#[derive(Subcommand, Debug)]
pub enum TheoryCommand {
    /// Print the static base state n(z), T(z), p(z) of a scene's layer (scene units).
    Base(BaseArgs),
    /// Print the convection threshold R_c and the critical mode of a scene, of every (F_r, K)
    /// of a sweep, or across values of F_r or K.
    Threshold(ThresholdArgs),
}

/// What the theory assumes about the scene.
#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// The base: `thermal`, a wall at T_0 = m (A omega)^2 / 2 (a thermal floor: its
    /// temperature); `flux`, the vibrating plate's energy flux with the floor temperature solved
    /// with the layer; `measured`, a wall at the temperature of the lowest grid row of a report
    /// (`--report`, or `theory base --compare`), or at `--floor-temperature`. `threshold` takes
    /// a comma-separated list and prints every combination with `--transport`.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "thermal")]
    pub base: Vec<BaseArg>,
    /// The transport coefficients: `dilute` (Khain & Meerson's) or `enskog` (dense-gas
    /// corrections at the local area fraction; docs/THEORY.md). A list, as `--base`.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "dilute")]
    pub transport: Vec<TransportArg>,
    /// With `--base measured`: the report (`sweep simulate --report-out`) whose lowest grid
    /// row gives T_0.
    #[arg(long, value_name = "REPORT.json")]
    pub report: Option<PathBuf>,
    /// Base temperature T_0 of a wall (implies `--base measured`; kept from before `--base`).
    #[arg(long, value_name = "T")]
    pub floor_temperature: Option<f64>,
    /// The top of the layer: the scene's elastic lid at L_z, or none.
    #[arg(long, value_enum, default_value_t = LidArg::Elastic)]
    pub lid: LidArg,
    /// Multiply the Enskog heat-flux coefficients (kappa* and mu*) by FACTOR: a diagnostic,
    /// not a model, of how far R_c moves with a heat flux as the simulation measures it
    /// (docs/THEORY.md, "The energy budget"). Only with `--transport enskog`.
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub heat_flux_factor: f64,
    /// The vibrating plate's injection: `expansion`, to second order in A omega over the gas's
    /// thermal speed; `exact`, the collision integral over the Maxwellian and the plate's phase
    /// (docs/THEORY.md, "The vibrating base"). Used by `--base flux` and by `--terms`.
    #[arg(long, value_enum, default_value_t = PlateArg::Expansion)]
    pub plate: PlateArg,
    /// Discretisation of the height.
    #[arg(long, value_enum, default_value_t = MethodArg::Chebyshev)]
    pub method: MethodArg,
    /// Grid intervals (Chebyshev: 40 converges R_c to 1e-4; finite differences need ~200).
    #[arg(long, value_name = "N")]
    pub resolution: Option<usize>,
    /// Cut the top of the layer where the base-state density falls below this fraction of its
    /// maximum (the near-vacuum above a cold, thin top spoils the eigenproblem; docs/THEORY.md).
    #[arg(long, value_name = "FRACTION", default_value_t = DEFAULT_CUT)]
    pub cut: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BaseArg {
    Thermal,
    Flux,
    Measured,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    Dilute,
    Enskog,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PlateArg {
    Expansion,
    Exact,
}

impl PlateArg {
    /// The plate of disk-plate restitution `e` with this injection.
    fn plate(self, e: f64) -> crate::theory::Plate {
        let plate = crate::theory::Plate::new(e);
        match self {
            PlateArg::Expansion => plate,
            PlateArg::Exact => plate.exact(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LidArg {
    Elastic,
    None,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    Chebyshev,
    FiniteDifference,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Csv,
    Json,
}

#[derive(Args, Debug)]
pub struct BaseArgs {
    /// The scene file (TOML).
    pub scene: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Number of equally spaced heights from 0 to L_z.
    #[arg(long, default_value_t = 101)]
    pub rows: usize,
    /// Compare with a simulation of this scene: a report written by `sweep simulate
    /// --report-out`. Prints, per row of the report's grid, the MD density and temperature
    /// averaged over the row's columns, the theory at the row's centre and their relative
    /// deviations (MD - theory) / theory, instead of the profile.
    #[arg(long, value_name = "REPORT.json")]
    pub compare: Option<PathBuf>,
    /// With `--compare`: the base temperature T_0 from the report, the MD temperature of its
    /// lowest grid row (the same as `--base measured`).
    #[arg(long, requires = "compare", conflicts_with = "floor_temperature")]
    pub measured_floor: bool,
    /// With `--compare`: the energy budget term by term instead (the report's run needs
    /// `observe.energy_budget`): per row the measured collisional loss beside the model's at
    /// the row's measured n and T, per interior edge the measured heat flux (kinetic plus
    /// collisional) beside the model's from the rows' n, T and their gradients, and the
    /// plate's injection beside the model's at the lowest row (`--transport` picks the model).
    #[arg(long, requires = "compare")]
    pub terms: bool,
    #[command(flatten)]
    pub model: ModelArgs,
}

#[derive(Args, Debug)]
pub struct ThresholdArgs {
    /// A scene file, a sweep file (with a `[sweep]` table) or a refine file (with `[refine]`:
    /// one threshold per boundary's `across` point).
    pub file: PathBuf,
    /// Vary one number of the file's scene(s): `F_r=0.1,0.3,1` (through g) or `K=0.05,0.1`
    /// (through N).
    #[arg(long, value_name = "KEY=V1,V2,...")]
    pub across: Option<String>,
    /// Print a JSON array of objects (froude, knudsen, base_model, transport, t_floor, r_c,
    /// mode, rolls, frequency, method, n, r_c_check, n_check, converged) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Skip the resolution check (R_c of the critical mode again at 3/2 the intervals;
    /// `converged` says whether the two agree to 0.1 %). The check costs about twice the search.
    #[arg(long)]
    pub no_check: bool,
    /// Largest R searched.
    #[arg(long, default_value_t = 1e4)]
    pub r_max: f64,
    #[command(flatten)]
    pub model: ModelArgs,
}

impl ModelArgs {
    /// Every (base, transport) combination asked for; `report` is the report that `measured`
    /// reads (`--report`, or `theory base --compare`).
    fn models(&self, report: Option<&Path>) -> anyhow::Result<Vec<(BaseModel, TransportModel)>> {
        let mut bases = Vec::new();
        let explicit = self.base.iter().any(|b| *b != BaseArg::Thermal) || self.base.len() > 1;
        if let Some(t) = self.floor_temperature {
            if !(t > 0.0 && t.is_finite()) {
                bail!("`--floor-temperature` = {t}: must be finite and > 0");
            }
            if explicit && self.base != [BaseArg::Measured] {
                bail!("`--floor-temperature` sets a measured base; it cannot go with `--base` other than `measured`");
            }
            bases.push(BaseModel::Measured(t));
        } else {
            for b in &self.base {
                bases.push(match b {
                    BaseArg::Thermal => BaseModel::Thermal,
                    BaseArg::Flux => BaseModel::Flux,
                    BaseArg::Measured => {
                        let path = report.or(self.report.as_deref()).context(
                            "`--base measured` needs a report: `--report REPORT.json` (or `--floor-temperature T`)",
                        )?;
                        let rows = report_rows(path)?;
                        let t = compare::floor_temperature(&rows).with_context(|| {
                            format!(
                                "`--base measured`: the report `{}` has no temperature in any grid row",
                                path.display()
                            )
                        })?;
                        BaseModel::Measured(t)
                    }
                });
            }
        }
        let mut out = Vec::new();
        for b in &bases {
            for t in &self.transport {
                let t = match t {
                    TransportArg::Dilute => TransportModel::Dilute,
                    TransportArg::Enskog => TransportModel::Enskog,
                };
                if !out.contains(&(*b, t)) {
                    out.push((*b, t));
                }
            }
        }
        Ok(out)
    }
    fn lid(&self) -> Lid {
        match self.lid {
            LidArg::Elastic => Lid::Elastic,
            LidArg::None => Lid::None,
        }
    }
    fn options(&self, r_max: f64) -> anyhow::Result<Options> {
        let method = match self.method {
            MethodArg::Chebyshev => Method::Chebyshev,
            MethodArg::FiniteDifference => Method::FiniteDifference,
        };
        let n = self.resolution.unwrap_or(method.default_intervals());
        if !(8..=400).contains(&n) {
            bail!("`--resolution` = {n}: allowed 8 to 400");
        }
        if !(r_max > 0.0 && r_max.is_finite()) {
            bail!("`--r-max` = {r_max}: must be finite and > 0");
        }
        if !(self.cut > 0.0 && self.cut < 0.1) {
            bail!(
                "`--cut` = {}: allowed between 0 and 0.1 (exclusive)",
                self.cut
            );
        }
        Ok(Options {
            resolution: Resolution {
                method,
                n,
                cut: self.cut,
            },
            r_max,
            ..Options::default()
        })
    }
}

pub fn run(args: TheoryArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        TheoryCommand::Base(a) => base(a),
        TheoryCommand::Threshold(a) => threshold_cmd(a),
    }
}

fn layer_of(
    scene: &SceneFile,
    path: &Path,
    (base, transport): (BaseModel, TransportModel),
    model: &ModelArgs,
) -> anyhow::Result<Layer> {
    let run = scene
        .clone()
        .into_run()
        .with_context(|| format!("in `{}`", path.display()))?;
    let mut layer = Layer::of(&run.scene, base, transport, model.lid())
        .with_context(|| format!("in `{}`", path.display()))?;
    let factor = model.heat_flux_factor;
    if factor != 1.0 {
        if !(factor.is_finite() && factor > 0.0) {
            bail!("--heat-flux-factor {factor}: must be finite and > 0");
        }
        match &mut layer.transport {
            Transport::Enskog { heat_flux, .. } => *heat_flux = factor,
            Transport::Dilute => bail!("--heat-flux-factor applies to `--transport enskog` only"),
        }
    }
    if model.plate == PlateArg::Exact {
        let Some(plate) = layer.plate else {
            bail!(
                "--plate exact needs a vibrating base (`base.kind = \"vibrating\"`) in `{}`",
                path.display()
            );
        };
        layer.plate = Some(plate.exact());
    }
    Ok(layer)
}

/// The horizontally averaged fields of species 1 in a `sweep simulate --report-out` report.
fn report_rows(path: &Path) -> anyhow::Result<Vec<RowAverage>> {
    #[derive(serde::Deserialize)]
    struct Report {
        fields: Option<crate::observe::Fields>,
    }
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot open the report `{}`", path.display()))?;
    if !file.metadata()?.is_file() {
        bail!("the report `{}` is not a regular file", path.display());
    }
    let report: Report =
        serde_json::from_reader(std::io::BufReader::new(file)).with_context(|| {
            format!(
                "`{}` is not a report of `sweep simulate --report-out`",
                path.display()
            )
        })?;
    let fields = report.fields.with_context(|| {
        format!(
            "the report `{}` has no `fields` (its run had no `[observe]` grid, or too short a window)",
            path.display()
        )
    })?;
    Ok(fields.row_averages(0))
}

/// `sweep theory base --format json`: the layer's numbers and its rows (profile or comparison).
/// `t0` is the floor temperature the model used (the solved one with the flux base) and
/// `froude` = m g L_z / t0; every row also names the model.
#[derive(Serialize)]
struct BaseJson<'a, Row> {
    froude: f64,
    knudsen: f64,
    dissipation: f64,
    t0: f64,
    base_model: &'static str,
    transport: &'static str,
    lid: Lid,
    method: &'static str,
    n: usize,
    rows: Vec<ModelRow<'a, Row>>,
}

/// A row with the model's names.
#[derive(Serialize)]
struct ModelRow<'a, Row> {
    base_model: &'static str,
    transport: &'static str,
    #[serde(flatten)]
    row: &'a Row,
}

impl<'a, Row: Serialize> BaseJson<'a, Row> {
    fn text(layer: &Layer, opts: &Options, rows: &'a [Row]) -> anyhow::Result<String> {
        let (base_model, transport) = (layer.base_model.name(), layer.transport.name());
        let j = BaseJson {
            froude: layer.froude,
            knudsen: layer.knudsen,
            dissipation: layer.dissipation,
            t0: layer.t0,
            base_model,
            transport,
            lid: layer.lid,
            method: opts.resolution.method.name(),
            n: opts.resolution.n,
            rows: rows
                .iter()
                .map(|row| ModelRow {
                    base_model,
                    transport,
                    row,
                })
                .collect(),
        };
        Ok(serde_json::to_string_pretty(&j)? + "\n")
    }
}

/// The report's energy budget (`observe.energy_budget`).
fn report_budget(path: &Path) -> anyhow::Result<crate::observe::EnergyBudgetReport> {
    #[derive(serde::Deserialize)]
    struct Report {
        energy_budget: Option<crate::observe::EnergyBudgetReport>,
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the report `{}`", path.display()))?;
    let report: Report = serde_json::from_str(&text).with_context(|| {
        format!(
            "`{}` is not a report of `sweep simulate --report-out`",
            path.display()
        )
    })?;
    report.energy_budget.with_context(|| {
        format!(
            "the report `{}` has no `energy_budget` (its scene needs `energy_budget = true` in `[observe]`)",
            path.display()
        )
    })
}

/// `theory base --compare REPORT --terms`: the budget's terms, measured and modelled.
fn print_terms(
    scene: &SceneFile,
    path: &Path,
    report: &Path,
    md: &[RowAverage],
    enskog: bool,
    plate: PlateArg,
    format: Format,
) -> anyhow::Result<ExitCode> {
    use crate::engine::{Floor, Vertical};
    use crate::theory::budget::{compare, Gas};
    let run = scene
        .clone()
        .into_run()
        .with_context(|| format!("in `{}`", path.display()))?;
    let sc = &run.scene;
    let Vertical::Walled {
        floor:
            Floor::Vibrating {
                amplitude,
                omega,
                restitution,
                ..
            },
    } = sc.vertical
    else {
        bail!(
            "`--terms` needs a vibrating base (`base.kind = \"vibrating\"`) in `{}`",
            path.display()
        );
    };
    let gas = Gas {
        diameter: sc.species[0].diameter,
        mass: sc.species[0].mass,
        restitution: sc.restitution[0],
        a_omega: amplitude * omega,
        plate: plate.plate(restitution),
        enskog,
    };
    let budget = report_budget(report)?;
    let c = compare(&gas, md, &budget);
    let out = match format {
        Format::Json => serde_json::to_string_pretty(&c)? + "\n",
        Format::Csv => {
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6e}"));
            let mut s = format!(
                "# injection per width: md {:.6e} +- {:.2e}, model {}\n",
                c.injection_md,
                c.injection_md_err,
                opt(c.injection_model)
            );
            s.push_str("row,z,density,temperature,loss_md,loss_md_err,loss_model\n");
            for (i, r) in c.rows.iter().enumerate() {
                s.push_str(&format!(
                    "{i},{},{},{},{:.6e},{:.2e},{}\n",
                    r.z,
                    r.density,
                    opt(r.temperature),
                    r.loss_md,
                    r.loss_md_err,
                    opt(r.loss_model)
                ));
            }
            s.push_str("edge,z,kinetic_md,collisional_md,flux_md,flux_md_err,flux_model\n");
            for (i, e) in c.edges.iter().enumerate() {
                s.push_str(&format!(
                    "{},{},{:.6e},{:.6e},{:.6e},{:.2e},{}\n",
                    i + 1,
                    e.z,
                    e.kinetic_md,
                    e.collisional_md,
                    e.flux_md,
                    e.flux_md_err,
                    opt(e.flux_model)
                ));
            }
            s
        }
    };
    print_data_ok(&out)
}

fn base(args: BaseArgs) -> anyhow::Result<ExitCode> {
    let scene = super::simulate::load_scene(&args.scene)?;
    let md = args.compare.as_deref().map(report_rows).transpose()?;
    let mut model_args = args.model.clone();
    if args.measured_floor {
        // `--measured-floor` is `--base measured` from the compared report.
        model_args.base = vec![BaseArg::Measured];
    }
    let report = args.compare.as_deref().or(args.model.report.as_deref());
    let models = model_args.models(report)?;
    if models.len() != 1 {
        bail!("`theory base` computes one model: give one `--base` and one `--transport`");
    }
    if let (true, Some(report), Some(md)) = (args.terms, args.compare.as_deref(), md.as_deref()) {
        if args.model.heat_flux_factor != 1.0 {
            bail!("--heat-flux-factor changes the threshold's model; `--terms` prints Enskog's own terms");
        }
        let enskog = models[0].1 == TransportModel::Enskog;
        return print_terms(
            &scene,
            &args.scene,
            report,
            md,
            enskog,
            args.model.plate,
            args.format,
        );
    }
    let layer = layer_of(&scene, &args.scene, models[0], &args.model)?;
    let opts = args.model.options(1e4)?;
    if !(2..=100_000).contains(&args.rows) {
        bail!("`--rows` = {}: allowed 2 to 100000", args.rows);
    }
    let (layer, state) = layer
        .resolved(opts.resolution)
        .with_context(|| format!("in `{}`", args.scene.display()))?;
    if let Some(md) = md {
        return print_comparison(
            &layer,
            &compare::against(&layer, &state, &md),
            args.format,
            opts,
        );
    }
    let rows = layer.profile(&state, args.rows);
    let mut out = String::new();
    match args.format {
        Format::Csv => {
            out.push_str("z,density,temperature,pressure\n");
            for r in &rows {
                out.push_str(&format!(
                    "{},{},{},{}\n",
                    r.z, r.density, r.temperature, r.pressure
                ));
            }
        }
        Format::Json => {
            out = BaseJson::text(&layer, &opts, &rows)?;
        }
    }
    print_data_ok(&out)
}

/// `sweep theory base --compare`: one line (csv) or object (json) per grid row.
fn print_comparison(
    layer: &Layer,
    rows: &[compare::RowComparison],
    format: Format,
    opts: Options,
) -> anyhow::Result<ExitCode> {
    let out = match format {
        Format::Csv => {
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
            let mut out = String::from(
                "z,density_md,density_md_err,density_theory,density_dev,\
                 temperature_md,temperature_md_err,temperature_theory,temperature_dev\n",
            );
            for r in rows {
                out.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{}\n",
                    r.z,
                    r.density_md,
                    opt(r.density_md_err),
                    r.density_theory,
                    r.density_dev,
                    opt(r.temperature_md),
                    opt(r.temperature_md_err),
                    r.temperature_theory,
                    opt(r.temperature_dev)
                ));
            }
            out
        }
        Format::Json => BaseJson::text(layer, &opts, rows)?,
    };
    print_data_ok(&out)
}

/// The scenes a threshold file stands for: the scene itself, one per distinct (F_r, K) of a
/// sweep, or one per boundary of a refine file (its `across` point, at the bracket's lower end:
/// R does not enter R_c).
fn scenes_of(path: &Path) -> anyhow::Result<Vec<SceneFile>> {
    let text = crate::config::read_input(path)?;
    let table = text.parse::<toml::Table>().ok();
    let has = |key: &str| table.as_ref().is_some_and(|t| t.contains_key(key));
    if has("refine") {
        let r = crate::refine::refine_text(&text, path)?;
        let mut out = Vec::new();
        for (i, b) in r.boundaries.iter().enumerate() {
            // A two-rolls point has two boundaries (from-lo, from-hi): one threshold.
            if r.boundaries[..i].iter().any(|p| p.fixed == b.fixed) {
                continue;
            }
            let plan = r.plan_probe(&b.fixed, b.search.lo, None, &[])?;
            let job = plan
                .jobs
                .into_iter()
                .last()
                .with_context(|| format!("in `{}`: a boundary plans no job", path.display()))?;
            out.push(job.scene);
        }
        return Ok(out);
    }
    if !has("sweep") {
        let scene = SceneFile::parse(&text)
            .map_err(|e| anyhow::anyhow!("in scene file `{}`: {e}", path.display()))?;
        return Ok(vec![scene]);
    }
    let plan = crate::plan::plan_file(path)?;
    let mut out: Vec<SceneFile> = Vec::new();
    let mut seen: Vec<(u64, u64)> = Vec::new();
    for job in plan.jobs {
        let n = crate::plan::numbers(&job.run);
        let key = (n.froude.unwrap_or(f64::NAN).to_bits(), n.knudsen.to_bits());
        if !seen.contains(&key) {
            seen.push(key);
            out.push(job.scene);
        }
    }
    Ok(out)
}

/// `F_r=...` or `K=...` applied to a scene.
fn across(scenes: Vec<SceneFile>, spec: &str) -> anyhow::Result<Vec<SceneFile>> {
    let (key, values) = spec
        .split_once('=')
        .with_context(|| format!("`--across {spec}`: expected KEY=V1,V2,..."))?;
    let values: Vec<f64> = values
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| *x > 0.0 && x.is_finite())
                .with_context(|| format!("`--across {key}`: `{v}` is not a number > 0"))
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = Vec::new();
    for scene in &scenes {
        for &v in &values {
            let mut s = scene.clone();
            match key.trim() {
                "F_r" | "froude" => {
                    let aw = s.base.amplitude * s.base.omega;
                    if aw.is_nan() || aw <= 0.0 {
                        bail!("`--across F_r` needs a vibrating base with amplitude and omega > 0");
                    }
                    s.gravity = v * aw * aw / (2.0 * s.box_.lz);
                }
                "K" | "knudsen" => {
                    let nl = crate::params::layers_from_knudsen(v);
                    let count = (nl * s.box_.lx / s.species[0].diameter).round();
                    if count < 1.0 {
                        bail!("`--across K={v}`: fewer than one disk in the box");
                    }
                    s.species[0].count = count as usize;
                }
                other => bail!("`--across {other}`: allowed keys are `F_r` and `K`"),
            }
            out.push(s);
        }
    }
    Ok(out)
}

fn threshold_cmd(args: ThresholdArgs) -> anyhow::Result<ExitCode> {
    let mut scenes = scenes_of(&args.file)?;
    if let Some(spec) = &args.across {
        scenes = across(scenes, spec)?;
    }
    let opts = Options {
        check: !args.no_check,
        ..args.model.options(args.r_max)?
    };
    let models = args.model.models(None)?;
    let mut results: Vec<Threshold> = Vec::new();
    for scene in &scenes {
        for &model in &models {
            let layer = layer_of(scene, &args.file, model, &args.model)?;
            let t = threshold::threshold(&layer, opts)
                .with_context(|| format!("in `{}`", args.file.display()))?;
            results.push(t);
        }
    }
    let out = if args.json {
        #[derive(Serialize)]
        struct Row<'a> {
            froude: f64,
            knudsen: f64,
            base_model: &'a str,
            transport: &'a str,
            t_floor: f64,
            r_c: Option<f64>,
            mode: Option<usize>,
            rolls: Option<usize>,
            frequency: Option<f64>,
            method: &'a str,
            n: usize,
            r_c_check: Option<f64>,
            n_check: Option<usize>,
            converged: Option<bool>,
            r_limit: Option<f64>,
        }
        let rows: Vec<Row> = results
            .iter()
            .map(|t| Row {
                froude: t.froude,
                knudsen: t.knudsen,
                base_model: t.base_model,
                transport: t.transport,
                t_floor: t.t_floor,
                r_c: t.r_c,
                mode: t.mode,
                rolls: t.rolls,
                frequency: t.frequency,
                method: t.method,
                n: t.n,
                r_c_check: t.r_c_check,
                n_check: t.n_check,
                converged: t.converged,
                r_limit: t.r_limit,
            })
            .collect();
        serde_json::to_string_pretty(&rows)? + "\n"
    } else {
        let mut s = String::from(
            "froude\tknudsen\tbase\ttransport\tt_floor\tr_c\tmode\trolls\tmethod\tconverged\n",
        );
        for t in &results {
            let opt = |v: Option<String>| v.unwrap_or_else(|| "none".into());
            s.push_str(&format!(
                "{:.4}\t{:.4}\t{}\t{}\t{:.5}\t{}\t{}\t{}\t{}\t{}\n",
                t.froude,
                t.knudsen,
                t.base_model,
                t.transport,
                t.t_floor,
                t.r_c.map_or_else(
                    || match t.r_limit {
                        Some(l) if l > 0.0 =>
                            format!("none up to R = {l:.4} (base state out of reach above)"),
                        Some(_) => "none up to R = 0 (no base state at any R tried)".to_string(),
                        None => format!("none up to R = {}", opts.r_max),
                    },
                    |r| format!("{r:.4}")
                ),
                opt(t.mode.map(|m| m.to_string())),
                opt(t.rolls.map(|m| m.to_string())),
                t.method,
                match (t.converged, t.r_c_check) {
                    (Some(true), _) => "yes".to_string(),
                    (Some(false), Some(r)) =>
                        format!("no ({r:.4} at N = {})", t.n_check.unwrap_or(0)),
                    (Some(false), None) => "no (no onset at the finer grid)".to_string(),
                    (None, _) => "-".to_string(),
                } + &match (t.r_c, t.r_limit) {
                    (Some(_), Some(l)) =>
                        format!(" (a mode's base state out of reach from R = {l:.4})"),
                    _ => String::new(),
                }
            ));
        }
        s
    };
    print_data_ok(&out)
}

/// Prints data on stdout (quietly done on a closed pipe) and succeeds.
fn print_data_ok(text: &str) -> anyhow::Result<ExitCode> {
    super::output::print_data(text)?;
    Ok(ExitCode::SUCCESS)
}
