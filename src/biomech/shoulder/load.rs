//! Reading a table-based shoulder ([`super::load`]): the model file, then one reader per
//! group of CSV tables (coordinates, joints and segments, the closed chain, wrap objects,
//! muscles, rhythm and constants), in the order the errors are reported.

use super::{
    das3_equilibrium, dynamics, muscles, Conoid, Contact, Coordinate, Csv, Element, FibreLengths,
    Shoulder, ShoulderSpec, WrapObject,
};
use crate::biomech::multibody::{Body, Joint, Multibody};
use crate::biomech::vec3;
use crate::spec::SpecError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The model file (for errors located at one of its keys) and the folder of its tables.
struct Tables<'a> {
    /// The model file.
    file: &'a Path,
    /// Its text.
    src: &'a str,
    /// The folder of the tables.
    dir: PathBuf,
}

/// The bodies of the tree, one per row of `joints.csv`, and their names.
struct Bodies {
    /// The bodies in tree order.
    bodies: Vec<Body>,
    /// Body name → index into `bodies`.
    index: HashMap<String, usize>,
}

/// The path points of each element: (point index, body, point in the body frame).
type Paths = HashMap<String, Vec<(usize, Option<usize>, [f64; 3])>>;

/// Loads a table-based shoulder model (see [`super::load`]).
pub(super) fn load(file: &Path, src: &str) -> Result<Shoulder, SpecError> {
    let spec = parse_spec(file, src)?;
    let t = Tables::open(file, src, &spec)?;
    let joints = t.read("joints.csv")?;
    let segments = t.read("segments.csv")?;
    let coords = t.read("coordinates.csv")?;
    for c in [&joints, &segments, &coords] {
        c.check_widths()?;
    }
    let mut coordinates = read_coordinates(&coords)?;
    t.override_ranges(&spec, &mut coordinates)?;
    let mut bodies = Bodies::from_joints(&joints, &coordinates)?;
    let seg_list = bodies.add_mass_properties(&segments)?;
    let ellipsoid = t.ellipsoid()?;
    let contacts = t.contacts(&bodies)?;
    let mut conoid = t.conoid(&bodies)?;
    let wraps = t.wraps(&bodies)?;
    let mut elements = t.elements(&bodies, &wraps, spec.muscle_model)?;
    let rhythm = t.rhythm()?;
    let passive_joint = t.passive_joint()?;
    t.apply_muscle_models(&spec, &mut elements)?;
    let glenoid = match &spec.glenoid {
        Some(g) => dynamics::Glenoid::from_spec(g).map_err(|m| t.top("glenoid", m))?,
        None => dynamics::Glenoid::dsem(),
    };
    let ndof = coordinates.len();
    let tree = Multibody {
        bodies: bodies.bodies,
        ndof,
        gravity: [0.0, -9.80665, 0.0],
    };
    let mut model = Shoulder {
        name: spec.name.clone(),
        tree,
        coordinates,
        segments: seg_list,
        ellipsoid,
        contacts,
        conoid: conoid.clone(),
        elements,
        wraps,
        scapulothoracic: spec.scapulothoracic,
        conoid_mode: spec.conoid,
        rhythm,
        passive_joint,
        glenoid,
    };
    let reference = t.reference_posture(&spec, ndof)?;
    conoid.reference_length = model.conoid_length(&reference);
    model.conoid = conoid;
    if spec.fibre_lengths == FibreLengths::AtReference {
        rescale_fibre_lengths(&mut model, &reference);
    }
    Ok(model)
}

/// [`FibreLengths::AtReference`]: l_opt and l_ts scaled so that l_path(q_ref) = l_opt + l_ts.
fn rescale_fibre_lengths(model: &mut Shoulder, reference: &[f64]) {
    let k = model.kinematics(reference);
    let lengths: Vec<f64> = (0..model.elements.len())
        .map(|i| model.element_length(&k, i))
        .collect();
    for (e, l) in model.elements.iter_mut().zip(lengths) {
        let s = l / (e.optimal_fiber_length + e.tendon_slack_length);
        e.optimal_fiber_length *= s;
        e.tendon_slack_length *= s;
    }
}

/// The model file, with the YAML error's line and column.
fn parse_spec(file: &Path, src: &str) -> Result<ShoulderSpec, SpecError> {
    serde_yaml::from_str(src).map_err(|e| {
        let (line, column) = e
            .location()
            .map(|l| (l.line(), l.column()))
            .unwrap_or((1, 1));
        SpecError {
            file: file.to_path_buf(),
            line,
            column,
            path: String::new(),
            message: e.to_string(),
        }
    })
}

/// `coordinates.csv`: the coordinates in DOF order.
fn read_coordinates(coords: &Csv) -> Result<Vec<Coordinate>, SpecError> {
    let mut coordinates = Vec::new();
    for r in &coords.rows {
        coordinates.push(Coordinate {
            name: coords.str(r, "coordinate")?.to_string(),
            default: coords.num(r, "default_rad")?,
            range: (coords.num(r, "min_rad")?, coords.num(r, "max_rad")?),
        });
    }
    Ok(coordinates)
}

impl Bodies {
    /// One body per row of `joints.csv` (the child), massless until
    /// [`Bodies::add_mass_properties`].
    fn from_joints(joints: &Csv, coordinates: &[Coordinate]) -> Result<Bodies, SpecError> {
        let mut bodies: Vec<Body> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for r in &joints.rows {
            let parent_name = joints.str(r, "parent_body")?;
            let child = joints.str(r, "child_body")?.to_string();
            let parent = match parent_name {
                "ground" => None,
                p => Some(*index.get(p).ok_or_else(|| {
                    joints.err(
                        r.0,
                        format!("unknown parent body '{p}' (bodies must come after their parents)"),
                    )
                })?),
            };
            let joint = joint(joints, r, coordinates)?;
            let location = joints.v3(
                r,
                [
                    "loc_x_in_parent_m",
                    "loc_y_in_parent_m",
                    "loc_z_in_parent_m",
                ],
            )?;
            index.insert(child.clone(), bodies.len());
            bodies.push(Body {
                joint_name: child.clone(),
                name: child,
                parent,
                location,
                joint,
                mass: 0.0,
                com: [0.0; 3],
                inertia: [[0.0; 3]; 3],
            });
        }
        Ok(Bodies { bodies, index })
    }

    /// `segments.csv`: mass, centre of mass and inertia of the named bodies; returns the
    /// named segments (name, body index).
    fn add_mass_properties(&mut self, segments: &Csv) -> Result<Vec<(String, usize)>, SpecError> {
        let mut seg_list = Vec::new();
        for r in &segments.rows {
            let name = segments.str(r, "segment")?;
            let &b = self.index.get(name).ok_or_else(|| {
                segments.err(r.0, format!("segment '{name}' is not a body of joints.csv"))
            })?;
            let m = segments.num(r, "mass_kg")?;
            if m < 0.0 {
                return Err(segments.err(r.0, format!("negative mass {m}")));
            }
            let com = segments.v3(r, ["com_x_m", "com_y_m", "com_z_m"])?;
            let [ixx, iyy, izz] = segments.v3(r, ["Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2"])?;
            let [ixy, ixz, iyz] = segments.v3(r, ["Ixy_kgm2", "Ixz_kgm2", "Iyz_kgm2"])?;
            let body = &mut self.bodies[b];
            body.mass = m;
            body.com = com;
            body.inertia = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]];
            seg_list.push((name.to_string(), b));
        }
        Ok(seg_list)
    }

    /// The body named `n` in a row at `line` of `tbl`; `None` for the ground.
    fn body(&self, tbl: &Csv, line: usize, n: &str) -> Result<Option<usize>, SpecError> {
        match n {
            "ground" => Ok(None),
            n => self
                .index
                .get(n)
                .copied()
                .map(Some)
                .ok_or_else(|| tbl.err(line, format!("unknown body '{n}'"))),
        }
    }

    /// The body named `n`, which must not be the ground.
    fn some_body(&self, tbl: &Csv, line: usize, n: &str) -> Result<usize, SpecError> {
        self.body(tbl, line, n)?
            .ok_or_else(|| tbl.err(line, "a point on the ground is not allowed here"))
    }
}

/// The joint of one row of `joints.csv`: a weld or a revolute about a unit axis.
fn joint(
    joints: &Csv,
    r: &(usize, Vec<String>),
    coordinates: &[Coordinate],
) -> Result<Joint, SpecError> {
    let jt = joints.str(r, "type")?;
    Ok(match jt {
        "weld" => Joint::Weld,
        "revolute" => {
            let name = joints.str(r, "coordinate")?;
            let coordinate = coordinates
                .iter()
                .position(|c| c.name == name)
                .ok_or_else(|| joints.err(r.0, format!("unknown coordinate '{name}'")))?;
            let a = joints.v3(r, ["axis_x", "axis_y", "axis_z"])?;
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if !(n > 0.5 && n < 1.5) {
                return Err(joints.err(r.0, format!("axis {a:?} is not a unit vector")));
            }
            Joint::revolute(coordinate, [a[0] / n, a[1] / n, a[2] / n])
        }
        other => return Err(joints.err(r.0, format!("unknown joint type '{other}'"))),
    })
}

impl<'a> Tables<'a> {
    /// Checks the format and the folder of the tables named by `spec`.
    fn open(file: &'a Path, src: &'a str, spec: &ShoulderSpec) -> Result<Tables<'a>, SpecError> {
        let t = Tables {
            file,
            src,
            dir: file.parent().unwrap_or(Path::new(".")).join(&spec.tables),
        };
        if spec.format != "das3_tables" {
            return Err(t.top(
                "format",
                format!("unknown format '{}'; expected das3_tables", spec.format),
            ));
        }
        if !t.dir.is_dir() {
            return Err(t.top("tables", format!("no folder {}", t.dir.display())));
        }
        Ok(t)
    }

    /// An error located at the key `path` of the model file.
    fn top(&self, path: &str, m: String) -> SpecError {
        let loc = crate::spec::Locator::new(self.src);
        let (line, column) = loc.find(path);
        SpecError {
            file: self.file.to_path_buf(),
            line,
            column,
            path: path.into(),
            message: m,
        }
    }

    /// The table `name` of the folder (row widths not checked).
    fn read(&self, name: &str) -> Result<Csv, SpecError> {
        Csv::read(&self.dir.join(name))
    }

    /// The table `name`, every row as wide as the header.
    fn read_checked(&self, name: &str) -> Result<Csv, SpecError> {
        let t = self.read(name)?;
        t.check_widths()?;
        Ok(t)
    }

    /// `thorax_ellipsoid.csv`: centre and radii of the thorax ellipsoid.
    fn ellipsoid(&self) -> Result<([f64; 3], [f64; 3]), SpecError> {
        let ell = self.read_checked("thorax_ellipsoid.csv")?;
        let er = ell
            .rows
            .first()
            .ok_or_else(|| ell.err(1, "the table is empty"))?;
        Ok((
            ell.v3(er, ["centre_x_m", "centre_y_m", "centre_z_m"])?,
            ell.v3(er, ["radius_x_m", "radius_y_m", "radius_z_m"])?,
        ))
    }

    /// `scapula_contact_points.csv`: the contact points in use.
    fn contacts(&self, bodies: &Bodies) -> Result<Vec<Contact>, SpecError> {
        let cp = self.read_checked("scapula_contact_points.csv")?;
        let mut contacts = Vec::new();
        for r in &cp.rows {
            if cp.str(r, "in_use")? != "1" {
                continue;
            }
            contacts.push(Contact {
                name: cp.str(r, "point")?.to_string(),
                body: bodies.some_body(&cp, r.0, cp.str(r, "body")?)?,
                point: cp.v3(r, ["x_m", "y_m", "z_m"])?,
                k: cp.num(r, "contact_stiffness_k_N_per_m")?,
                eps: cp.num(r, "contact_eps")?,
            });
        }
        Ok(contacts)
    }

    /// `conoid.csv`: the conoid ligament (its reference length still 0).
    fn conoid(&self, bodies: &Bodies) -> Result<Conoid, SpecError> {
        let co = self.read_checked("conoid.csv")?;
        let cr = co
            .rows
            .first()
            .ok_or_else(|| co.err(1, "the table is empty"))?;
        Ok(Conoid {
            origin: (
                bodies.some_body(&co, cr.0, co.str(cr, "origin_body")?)?,
                co.v3(cr, ["origin_x_m", "origin_y_m", "origin_z_m"])?,
            ),
            insertion: (
                bodies.some_body(&co, cr.0, co.str(cr, "insertion_body")?)?,
                co.v3(cr, ["insertion_x_m", "insertion_y_m", "insertion_z_m"])?,
            ),
            slack: co.num(cr, "slack_length_m")?,
            k: co.num(cr, "stiffness_N_per_m")?,
            eps: co.num(cr, "eps_m")?,
            reference_length: 0.0,
        })
    }

    /// `wrap_objects.csv`: the wrap objects.
    fn wraps(&self, bodies: &Bodies) -> Result<Vec<WrapObject>, SpecError> {
        let wo = self.read_checked("wrap_objects.csv")?;
        let mut wraps = Vec::new();
        for r in &wo.rows {
            wraps.push(wrap_object(&wo, r, bodies)?);
            let q = wo.str(r, "quadrant")?;
            if crate::biomech::wrap::Quadrant::parse(q).is_none() {
                return Err(wo.err(r.0, format!("unknown quadrant '{q}'")));
            }
        }
        Ok(wraps)
    }

    /// `muscles.csv` and `muscle_path_points.csv`: the muscle elements, all of contraction
    /// model `model`.
    fn elements(
        &self,
        bodies: &Bodies,
        wraps: &[WrapObject],
        model: muscles::ContractionModel,
    ) -> Result<Vec<Element>, SpecError> {
        let mu = self.read_checked("muscles.csv")?;
        let pp = self.read_checked("muscle_path_points.csv")?;
        let mut paths = path_points(&pp, bodies)?;
        let mut elements = Vec::new();
        for r in &mu.rows {
            elements.push(element(&mu, r, &mut paths, wraps, model)?);
        }
        if let Some(extra) = paths.keys().next() {
            return Err(pp.err(1, format!("path points of an unknown element '{extra}'")));
        }
        Ok(elements)
    }

    /// `shoulder_rhythm_degroot_brand_2001.csv`: the rhythm regression.
    fn rhythm(&self) -> Result<Vec<(String, [f64; 5])>, SpecError> {
        let rh = self.read_checked("shoulder_rhythm_degroot_brand_2001.csv")?;
        let mut rhythm = Vec::new();
        for r in &rh.rows {
            rhythm.push((
                rh.str(r, "output_angle")?.to_string(),
                [
                    rh.num(r, "intercept_deg")?,
                    rh.num(r, "coef_humerus_plane_Hy")?,
                    rh.num(r, "coef_humerus_elevation_Hz")?,
                    rh.num(r, "coef_rest_angle")?,
                    rh.num(r, "rest_angle_deg")?,
                ],
            ));
        }
        Ok(rhythm)
    }

    /// `model_constants.csv`: the DAS3 passive joint moments (K1, K2, B).
    fn passive_joint(&self) -> Result<(f64, f64, f64), SpecError> {
        let mc = self.read_checked("model_constants.csv")?;
        let constant = |name: &str| -> Result<f64, SpecError> {
            let r = mc
                .rows
                .iter()
                .find(|r| mc.str(r, "parameter").ok() == Some(name))
                .ok_or_else(|| mc.err(1, format!("no parameter '{name}'")))?;
            mc.num(r, "value")
        };
        Ok((
            constant("passive_joint_K1")?,
            constant("passive_joint_K2")?,
            constant("passive_joint_B")?,
        ))
    }

    /// The per-element contraction models of the model file (`muscle_models`).
    fn apply_muscle_models(
        &self,
        spec: &ShoulderSpec,
        elements: &mut [Element],
    ) -> Result<(), SpecError> {
        for (name, m) in &spec.muscle_models {
            let e = elements
                .iter_mut()
                .find(|e| &e.name == name)
                .ok_or_else(|| {
                    self.top(
                        &format!("muscle_models.{name}"),
                        format!("unknown element '{name}'"),
                    )
                })?;
            e.model = *m;
        }
        Ok(())
    }

    /// `ranges_deg`: the model file's joint ranges in place of `coordinates.csv`'s.
    fn override_ranges(
        &self,
        spec: &ShoulderSpec,
        coordinates: &mut [Coordinate],
    ) -> Result<(), SpecError> {
        for (name, [lo, hi]) in &spec.ranges_deg {
            let path = format!("ranges_deg.{name}");
            let Some(c) = coordinates.iter().position(|c| &c.name == name) else {
                let names: Vec<&str> = coordinates.iter().map(|c| c.name.as_str()).collect();
                return Err(self.top(
                    &path,
                    format!(
                        "unknown coordinate `{name}` (the model's: {})",
                        names.join(", ")
                    ),
                ));
            };
            let c = &mut coordinates[c];
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(self.top(
                    &path,
                    format!("a range needs finite [min, max] with min < max, got [{lo}, {hi}]"),
                ));
            }
            c.range = (lo.to_radians(), hi.to_radians());
        }
        Ok(())
    }

    /// The posture of the rigid conoid's length and of `fibre_lengths: at_reference`: the
    /// model file's or the DAS3 equilibrium.
    fn reference_posture(&self, spec: &ShoulderSpec, ndof: usize) -> Result<Vec<f64>, SpecError> {
        Ok(match &spec.reference_posture {
            Some(p) if p.len() == ndof && p.iter().all(|v| v.is_finite()) => p.clone(),
            Some(p) => {
                return Err(self.top(
                    "reference_posture",
                    format!("{} finite angles needed, got {}", ndof, p.len()),
                ))
            }
            None => das3_equilibrium(),
        })
    }
}

/// One row of `wrap_objects.csv` (its quadrant checked by the caller).
fn wrap_object(
    wo: &Csv,
    r: &(usize, Vec<String>),
    bodies: &Bodies,
) -> Result<WrapObject, SpecError> {
    let shape = wo.str(r, "shape")?.to_string();
    if !["ellipsoid", "sphere", "cylinder"].contains(&shape.as_str()) {
        return Err(wo.err(r.0, format!("unknown wrap shape '{shape}'")));
    }
    let rad = |n: &str| -> Result<f64, SpecError> {
        if wo.str(r, n)?.is_empty() {
            Ok(f64::NAN)
        } else {
            wo.num(r, n)
        }
    };
    Ok(WrapObject {
        name: wo.str(r, "wrap_object")?.to_string(),
        body: bodies.some_body(wo, r.0, wo.str(r, "body")?)?,
        centre: wo.v3(r, ["centre_x_m", "centre_y_m", "centre_z_m"])?,
        rotation: wo.v3(r, ["rot_x_rad", "rot_y_rad", "rot_z_rad"])?,
        radii: [rad("radius_x_m")?, rad("radius_y_m")?, rad("radius_z_m")?],
        length: if shape == "cylinder" {
            Some(wo.num(r, "cylinder_length_m")?)
        } else {
            None
        },
        quadrant: wo.str(r, "quadrant")?.to_string(),
        frame: {
            let [ax, ay, az] = wo.v3(r, ["rot_x_rad", "rot_y_rad", "rot_z_rad"])?;
            let rx = vec3::axis_angle([1.0, 0.0, 0.0], ax);
            let ry = vec3::axis_angle([0.0, 1.0, 0.0], ay);
            let rz = vec3::axis_angle([0.0, 0.0, 1.0], az);
            vec3::matmul(&vec3::matmul(&rx, &ry), &rz)
        },
        shape,
    })
}

/// `muscle_path_points.csv`: the path points of every element, in file order.
fn path_points(pp: &Csv, bodies: &Bodies) -> Result<Paths, SpecError> {
    let mut paths: Paths = HashMap::new();
    for r in &pp.rows {
        let el = pp.str(r, "element")?.to_string();
        let k: usize = pp
            .str(r, "point_index")?
            .parse()
            .map_err(|_| pp.err(r.0, "point_index is not a whole number"))?;
        let b = bodies.body(pp, r.0, pp.str(r, "body")?)?;
        paths
            .entry(el)
            .or_default()
            .push((k, b, pp.v3(r, ["x_m", "y_m", "z_m"])?));
    }
    Ok(paths)
}

/// One row of `muscles.csv`, taking its path points out of `paths`.
fn element(
    mu: &Csv,
    r: &(usize, Vec<String>),
    paths: &mut Paths,
    wraps: &[WrapObject],
    model: muscles::ContractionModel,
) -> Result<Element, SpecError> {
    let name = mu.str(r, "element")?.to_string();
    let mut pts = paths.remove(&name).ok_or_else(|| {
        mu.err(
            r.0,
            format!("element '{name}' has no points in muscle_path_points.csv"),
        )
    })?;
    pts.sort_by_key(|p| p.0);
    let n: usize = mu
        .str(r, "n_path_points")?
        .parse()
        .map_err(|_| mu.err(r.0, "n_path_points is not a whole number"))?;
    if pts.len() != n || pts.len() < 2 {
        return Err(mu.err(
            r.0,
            format!(
                "element '{name}': {n} path points here, {} in muscle_path_points.csv",
                pts.len()
            ),
        ));
    }
    let mut wl = Vec::new();
    for w in ["wrap1_object", "wrap2_object"] {
        let wn = mu.str(r, w)?;
        if !wn.is_empty() {
            let i = wraps.iter().position(|o| o.name == wn).ok_or_else(|| {
                mu.err(r.0, format!("element '{name}': unknown wrap object '{wn}'"))
            })?;
            wl.push(i);
        }
    }
    Ok(Element {
        group: mu.str(r, "muscle_group")?.to_string(),
        path: pts.into_iter().map(|(_, b, p)| (b, p)).collect(),
        wraps: wl,
        max_isometric_force: mu.num(r, "max_isometric_force_N")?,
        optimal_fiber_length: mu.num(r, "optimal_fiber_length_m")?,
        tendon_slack_length: mu.num(r, "tendon_slack_length_m")?,
        pennation: mu.num(r, "pennation_at_optimal_rad")?,
        tau: (mu.num(r, "tau_act_s")?, mu.num(r, "tau_deact_s")?),
        pee_slack: mu.num(r, "pee_slack_lopt")?,
        vmax: mu.num(r, "max_contraction_velocity_lopt_per_s")?,
        model,
        name,
    })
}
