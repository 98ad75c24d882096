//! Granular hydrodynamics of the scene's layer (Khain & Meerson, Phys. Rev. E 67, 021306 (2003)):
//! the base state n(z), T(z), its linear stability, and the convection threshold R_c(F_r, K).
//!
//! Pure computation: no I/O. Dilute hard disks (mass m, diameter sigma) obey the Navier-Stokes
//! granular hydrodynamics with the Boltzmann-Chapman-Enskog transport coefficients
//!   eta = (1 / (2 sigma)) (m T / pi)^(1/2),  kappa = (2 / sigma) (T / (pi m))^(1/2),
//! and the collisional loss per unit area I = 2 pi^(1/2) (1 - r) sigma n^2 T^(3/2) / m^(1/2)
//! (the first order in 1 - r of sqrt(pi) (1 - r^2) sigma n^2 T^(3/2) / m^(1/2)).
//! Scaling z by L_z, n by <n> = N / (L_x L_z), T by the base temperature T_0 and t by
//! L_z (m / T_0)^(1/2) leaves three numbers, exactly the paper's:
//!   F = m g L_z / T_0 (= F_r for T_0 = m (A omega)^2 / 2),  K = 2 / (sqrt(pi) N_layers),
//!   R = pi (1 - r) N_layers^2,
//! K multiplies heat conduction and collisional loss, K / 4 viscosity (docs/THEORY.md).

pub mod base;
pub mod budget;
pub mod closure_base;
pub mod closure_stability;
pub mod compare;
pub mod enskog;
pub mod flux;
pub mod grid;
pub mod plate;
pub mod stability;
pub mod threshold;
pub mod transport;

pub use base::BaseState;
pub use grid::{Grid, Method, Resolution, DEFAULT_CUT};
pub use plate::Plate;
pub use threshold::{Options, Threshold};
pub use transport::Transport;

use serde::{Deserialize, Serialize};

use crate::engine::{Floor, Lateral, Scene, Vertical};

/// What the theory cannot compute, or where it failed; every variant names the value.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TheoryError {
    #[error("the theory covers one species; the scene has {0} (`[[species]]` appears {0} times)")]
    TwoSpecies(usize),
    #[error("the theory needs a floor that injects energy; the scene is periodic in z (`base.kind = \"periodic\"`)")]
    PeriodicVertical,
    #[error("the theory needs gravity > 0; `gravity` = {0}")]
    NoGravity(f64),
    #[error("the vibrating base injects no energy: `base.amplitude` = {amplitude}, `base.omega` = {omega} (both must be > 0)")]
    NoEnergyInput { amplitude: f64, omega: f64 },
    #[error("`{name}` = {value} is out of range: {allowed}")]
    OutOfRange {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("the base state does not converge at F = {froude}, R = {dissipation} (continuation reached R = {reached}, residual {residual:e})")]
    BaseNotConverged {
        froude: f64,
        dissipation: f64,
        reached: f64,
        residual: f64,
    },
    #[error("the elastic layer is unstable at F = {froude}, K = {knudsen}, k = {k}: a numerical failure (resolution too low?)")]
    UnstableElastic { froude: f64, knudsen: f64, k: f64 },
    #[error("the stability eigenproblem failed: {0}")]
    Eigen(&'static str),
    #[error("the vibrating base's energy balance has no solution at F_r = {froude}, R = {dissipation} (reached T_b / (m (A omega)^2 / 2) = {tau}): {cause}")]
    NoFloorBalance {
        froude: f64,
        dissipation: f64,
        tau: f64,
        cause: FloorFailure,
    },
    #[error("the flux base needs a vibrating base (`base.kind = \"vibrating\"`); this scene's floor is thermal")]
    FluxNeedsPlate,
}

/// Why the vibrating base's energy balance (`flux`) has no solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FloorFailure {
    /// No loss in the gas and none at the plate: nothing balances the injection.
    Unbounded,
    /// The floor temperature the balance implies is not positive and finite.
    NoImpliedFloor,
    /// The secant search did not settle: the residual jumps across zero, as it does where a
    /// cold, collapsing layer is cut at a grid node that moves with T_b.
    Unsettled,
}

impl std::fmt::Display for FloorFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FloorFailure::Unbounded => {
                "an elastic gas on an elastic plate heats without bound"
            }
            FloorFailure::NoImpliedFloor => {
                "the floor temperature the balance implies is not positive and finite"
            }
            FloorFailure::Unsettled => {
                "the search for the floor temperature did not settle in 60 secant steps (the layer is too cold and dense for the model here)"
            }
        })
    }
}

impl TheoryError {
    /// For the errors that mean "out of reach", not "wrong input": the R at which the base
    /// state was sought and the largest R its solve reached (its Newton continuation, or the
    /// plate's energy balance, failed in between).
    pub fn out_of_reach_at(&self) -> Option<(f64, f64)> {
        match *self {
            TheoryError::BaseNotConverged {
                dissipation,
                reached,
                ..
            } => Some((dissipation, reached)),
            TheoryError::NoFloorBalance { dissipation, .. } => Some((dissipation, dissipation)),
            _ => None,
        }
    }
}

/// The energy source at z = 0, as the theory sees it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseModel {
    /// A wall at fixed T_0 from the scene: m (A omega)^2 / 2 for a vibrating base (the paper's
    /// mapping behind F_r = 2 g L_z / (A omega)^2), the wall's temperature for a thermal one.
    Thermal,
    /// A wall at a given T_0, e.g. the temperature measured near the floor in a simulation.
    Measured(f64),
    /// The vibrating plate's energy flux (`plate`), the floor temperature solved with the layer
    /// (`flux`).
    Flux,
}

impl BaseModel {
    pub fn name(&self) -> &'static str {
        match self {
            BaseModel::Thermal => "thermal",
            BaseModel::Measured(_) => "measured",
            BaseModel::Flux => "flux",
        }
    }
}

/// Which transport the theory uses (the closure itself, [`Transport`], carries the scene's
/// area fraction and restitution).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportModel {
    Dilute,
    Enskog,
}

/// The top of the layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lid {
    /// An elastic lid at z = L_z (the scene's box). Where L_z exceeds 16 barometric heights at
    /// T_0 (F > 16), the layer is cut there instead: the gas above holds less than e^-16 of the
    /// mass, and its near-vacuum would only spoil the conditioning of the eigenproblem.
    Elastic,
    /// No lid: the layer is cut where the barometric density at T_0 has dropped by e^-16
    /// (1e-7), with no flux through the cut.
    None,
}

/// The dimensionless problem of one scene: F, K, R, the box's aspect and side walls, the lid,
/// and the scales that turn scaled profiles back into the scene's units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Layer {
    /// F = m g L_z / T_0.
    pub froude: f64,
    /// K = 2 / (sqrt(pi) N_layers).
    pub knudsen: f64,
    /// R = pi (1 - r) N_layers^2.
    pub dissipation: f64,
    /// L_x / L_z.
    pub aspect: f64,
    pub lateral: Lateral,
    pub lid: Lid,
    /// L_z.
    pub lz: f64,
    /// T_0.
    pub t0: f64,
    /// <n> = N / (L_x L_z).
    pub n_mean: f64,
    /// m.
    pub mass: f64,
    /// The base's model; with `Flux`, `t0` and `froude` refer to T_ref = m (A omega)^2 / 2
    /// until [`Layer::resolved`] puts in the solved floor temperature.
    pub base_model: BaseModel,
    pub transport: Transport,
    /// The scene's vibrating plate (disk-plate restitution), if it has one.
    pub plate: Option<Plate>,
}

/// Barometric decay e^-16 at which a layer without lid is cut.
const CUT: f64 = 16.0;

impl Layer {
    /// The layer of a validated scene (one species with disks). Its F_r, K, R come from
    /// `params::Dimensionless` (one place for the paper's numbers); T_0 from `base`.
    pub fn of(
        scene: &Scene,
        base: BaseModel,
        transport: TransportModel,
        lid: Lid,
    ) -> Result<Layer, TheoryError> {
        // A second species without disks (a mixture sweep's chi = 0) is no second species.
        if scene.counts.iter().skip(1).any(|&c| c > 0) {
            return Err(TheoryError::TwoSpecies(scene.species.len()));
        }
        if scene.vertical == Vertical::Periodic {
            return Err(TheoryError::PeriodicVertical);
        }
        if scene.gravity.is_nan() || scene.gravity <= 0.0 {
            return Err(TheoryError::NoGravity(scene.gravity));
        }
        let mass = scene.species[0].mass;
        let plate = match &scene.vertical {
            Vertical::Walled {
                floor: Floor::Vibrating { restitution, .. },
            } => Some(Plate::new(*restitution)),
            _ => None,
        };
        let t0 = match (&scene.vertical, base) {
            (Vertical::Periodic, _) => return Err(TheoryError::PeriodicVertical),
            (_, BaseModel::Measured(t)) => t,
            (
                Vertical::Walled {
                    floor: Floor::Thermal { .. },
                },
                BaseModel::Flux,
            ) => return Err(TheoryError::FluxNeedsPlate),
            (
                Vertical::Walled {
                    floor:
                        Floor::Vibrating {
                            amplitude, omega, ..
                        },
                },
                BaseModel::Thermal | BaseModel::Flux,
            ) => {
                if !(*amplitude > 0.0 && *omega > 0.0) {
                    return Err(TheoryError::NoEnergyInput {
                        amplitude: *amplitude,
                        omega: *omega,
                    });
                }
                mass * (amplitude * omega).powi(2) / 2.0
            }
            (
                Vertical::Walled {
                    floor: Floor::Thermal { temperature },
                },
                BaseModel::Thermal,
            ) => *temperature,
        };
        if !(t0 > 0.0 && t0.is_finite()) {
            return Err(TheoryError::OutOfRange {
                name: "base temperature T_0",
                value: t0,
                allowed: "finite and > 0",
            });
        }
        let numbers = crate::params::Dimensionless::of(scene);
        let n_mean = scene.n() as f64 / (scene.lx * scene.lz);
        let sigma = scene.species[0].diameter;
        let transport = match transport {
            TransportModel::Dilute => Transport::Dilute,
            TransportModel::Enskog => Transport::Enskog {
                area_fraction: std::f64::consts::PI * n_mean * sigma * sigma / 4.0,
                restitution: scene.r(0, 0),
                heat_flux: 1.0,
            },
        };
        let layer = Layer {
            froude: mass * scene.gravity * scene.lz / t0,
            knudsen: numbers.knudsen,
            dissipation: numbers.dissipation,
            aspect: scene.lx / scene.lz,
            lateral: scene.lateral,
            lid,
            lz: scene.lz,
            t0,
            n_mean,
            mass,
            base_model: base,
            transport,
            plate,
        };
        layer.check()?;
        Ok(layer)
    }

    /// Every number finite and in the theory's range.
    pub fn check(&self) -> Result<(), TheoryError> {
        let checks: [(&'static str, f64, bool, &'static str); 4] = [
            ("F", self.froude, self.froude > 0.0, "finite and > 0"),
            ("K", self.knudsen, self.knudsen > 0.0, "finite and > 0"),
            (
                "R",
                self.dissipation,
                self.dissipation >= 0.0,
                "finite and >= 0 (restitution r <= 1)",
            ),
            (
                "L_x / L_z",
                self.aspect,
                self.aspect > 0.0,
                "finite and > 0",
            ),
        ];
        for (name, value, ok, allowed) in checks {
            if !(ok && value.is_finite()) {
                return Err(TheoryError::OutOfRange {
                    name,
                    value,
                    allowed,
                });
            }
        }
        Ok(())
    }

    /// Height of the computed layer in units of L_z: 1 under the lid (at most 16 / F); without
    /// lid, where the barometric density at T_0 is e^-16 of the floor's.
    pub fn height(&self) -> f64 {
        match self.lid {
            Lid::Elastic => (CUT / self.froude).min(1.0),
            Lid::None => CUT / self.froude,
        }
    }

    /// The scaled wavenumber k L_z of lateral mode `mode` (1, 2, ...): m pi L_z / L_x between
    /// fixed side walls, 2 m pi L_z / L_x in a periodic box.
    pub fn wavenumber(&self, mode: usize) -> f64 {
        let m = mode as f64 * std::f64::consts::PI / self.aspect;
        match self.lateral {
            Lateral::Fixed => m,
            Lateral::Periodic => 2.0 * m,
        }
    }

    /// Convection rolls of lateral mode `mode`: a roll per half wavelength.
    pub fn rolls(&self, mode: usize) -> usize {
        match self.lateral {
            Lateral::Fixed => mode,
            Lateral::Periodic => 2 * mode,
        }
    }

    /// Whether this layer is the original model (a wall at T_0, dilute transport), computed by
    /// `base` and `stability` exactly as before the other models existed.
    pub fn is_khain_meerson(&self) -> bool {
        self.base_model != BaseModel::Flux && self.transport == Transport::Dilute
    }

    /// The base state at this layer's R (with the flux base: the self-consistent one, scaled
    /// by its own floor temperature; [`Layer::resolved`] gives the layer that goes with it).
    pub fn base_state(&self, res: Resolution) -> Result<BaseState, TheoryError> {
        self.state_at(self.dissipation, res)
    }

    /// The base state at dissipation `r`.
    pub fn state_at(&self, r: f64, res: Resolution) -> Result<BaseState, TheoryError> {
        match (self.base_model, self.transport) {
            (BaseModel::Flux, _) => Ok(self.floor_at(r, res)?.state),
            (_, Transport::Dilute) => base::solve_trimmed(self.froude, r, self.height(), res),
            (_, tr) => base::trimmed(self.height(), res, |h| {
                closure_base::solve(tr, self.froude, r, h, res.method, res.n)
            }),
        }
    }

    /// The energy balance of the flux base at dissipation `r`.
    pub fn flux_problem(&self, r: f64) -> Result<flux::FluxProblem, TheoryError> {
        Ok(flux::FluxProblem {
            froude_ref: self.froude,
            knudsen: self.knudsen,
            dissipation: r,
            transport: self.transport,
            plate: self.plate.ok_or(TheoryError::FluxNeedsPlate)?,
            lidded: self.lid == Lid::Elastic,
        })
    }

    /// The solved floor of the flux base at dissipation `r`.
    pub fn floor_at(&self, r: f64, res: Resolution) -> Result<flux::Floor, TheoryError> {
        self.flux_problem(r)?.solve(res)
    }

    /// The layer with the floor temperature the model uses at its own R (the flux base's
    /// solved T_b; the others' T_0), and its base state.
    pub fn resolved(&self, res: Resolution) -> Result<(Layer, BaseState), TheoryError> {
        if self.base_model != BaseModel::Flux {
            return Ok((self.clone(), self.base_state(res)?));
        }
        let fl = self.floor_at(self.dissipation, res)?;
        let layer = Layer {
            t0: self.t0 * fl.tau,
            froude: self.froude / fl.tau,
            ..self.clone()
        };
        Ok((layer, fl.state))
    }

    /// The leading growth rate of lateral wavenumber `k` at dissipation `r`, and the floor
    /// temperature it was computed with.
    pub fn growth(
        &self,
        r: f64,
        k: f64,
        res: Resolution,
    ) -> Result<(nalgebra::Complex<f64>, f64), TheoryError> {
        use closure_stability::{growth_rates, BaseCondition};
        let (state, bc, t_floor) = match self.base_model {
            BaseModel::Flux => {
                let fl = self.floor_at(r, res)?;
                let plate = self.plate.ok_or(TheoryError::FluxNeedsPlate)?;
                let bc = BaseCondition::Flux { tau: fl.tau, plate };
                (fl.state, bc, self.t0 * fl.tau)
            }
            _ => (self.state_at(r, res)?, BaseCondition::Temperature, self.t0),
        };
        Ok((growth_rates(&state, self.knudsen, k, bc)?[0], t_floor))
    }
}

/// One row of a base-state profile in the scene's units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ProfileRow {
    pub z: f64,
    /// Number density n (disks per unit area).
    pub density: f64,
    /// Granular temperature T (m <v^2> / 2 in 2D).
    pub temperature: f64,
    /// Pressure n T.
    pub pressure: f64,
}

impl Layer {
    /// The base state at `rows` equally spaced heights from 0 to L_z, in the scene's units.
    pub fn profile(&self, base: &BaseState, rows: usize) -> Vec<ProfileRow> {
        let rows = rows.max(2);
        (0..rows)
            .map(|i| {
                let zs = i as f64 / (rows - 1) as f64;
                let (nu, th) = base.at(zs);
                let density = nu * self.n_mean;
                let temperature = th * self.t0;
                ProfileRow {
                    z: zs * self.lz,
                    density,
                    temperature,
                    pressure: density * temperature,
                }
            })
            .collect()
    }
}
