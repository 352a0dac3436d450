//! Checkpoint files and their checks: a world restored from a checkpoint is checked completely
//! before it runs, and a checkpoint file carries a checksum of its content.
//!
//! # The file
//!
//! A checkpoint file is JSON: an envelope `{"format": FILE_FORMAT, "kind": "mill" | "ore-mill" |
//! "scene", "checksum": "sha256:<hex>", "payload": ...}` around the state ([`crate::mill::MillCheckpoint`],
//! [`crate::ore_mill::OreMillCheckpoint`], or the bare [`World`] of a scene), written by [`seal`].
//! The checksum is the SHA-256 of the payload's bytes exactly as they stand in the file; [`open`]
//! recomputes it and refuses a file whose content no longer matches (edited or damaged). The
//! payloads keep their own format tags ([`crate::mill::MillCheckpoint::FORMAT`], ...), whose
//! layout the envelope does not change. A file of an earlier version (the bare payload, no
//! envelope) is still read, but it is [`Opened::verified`] `false`: the caller warns that an
//! edit cannot be detected; its content is checked like any other.
//!
//! # The checks
//!
//! [`validate_world`] checks every length, index and count of a world against the others (the
//! per-particle arrays, ids, materials, contact and wall lists, breakage state, drum, planes,
//! meshes), that every float of it is finite, the time step positive and the step counter
//! consistent with the time, so that a damaged or edited checkpoint gives an error naming the
//! field and the index, never a panic, a hang or a huge allocation. The library calls it wherever
//! a world is restored ([`crate::mill::run_mill_from`], [`crate::ore_mill::run_ore_mill_from`],
//! [`crate::scene::run_scene_from`]), before the checks that the checkpoint is of the same mill or
//! scene (`scene.rs` checks that of a scene).

use serde::de::DeserializeOwned;
use serde::ser::{self, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{DemError, Result};
use crate::mesh::mesh_wall_ids;
use crate::state::FREE;
use crate::walls::{WALL_END_Y0, WALL_END_YL, WALL_SHELL, lifter_wall_id};
use crate::world::World;

/// The format tag of the checkpoint envelope of this version (see the module docs).
pub const FILE_FORMAT: &str = "comminute-checkpoint-2";

/// Most materials of a world's material table (its `n x n` pair entries are checked before use).
pub const MAX_MATERIALS: usize = 1024;
/// Most lifter bars of a drum (their wall ids must stay below those of the planes).
pub const MAX_LIFTERS: usize = 900;
/// Most bins of a shell histogram.
pub const MAX_HISTOGRAM_BINS: usize = 1 << 20;
/// Most progeny size classes per octave of a breakage model.
pub const MAX_CLASSES_PER_OCTAVE: usize = 1000;
/// Most placement tries per progeny of a breakage model.
pub const MAX_PLACEMENT_TRIES: usize = 100_000;

/// What a checkpoint file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckpointKind {
    /// A [`MillCheckpoint`](crate::mill::MillCheckpoint) (`dem mill`, `dem run` of a `[mill]`).
    Mill,
    /// An [`OreMillCheckpoint`](crate::ore_mill::OreMillCheckpoint) (`dem run` of a `[mill]` with `[ore]`).
    OreMill,
    /// The [`World`] of a scene (`dem run` of a scene).
    Scene,
}

impl CheckpointKind {
    /// The name in the envelope's `kind`.
    pub fn name(self) -> &'static str {
        match self {
            CheckpointKind::Mill => "mill",
            CheckpointKind::OreMill => "ore-mill",
            CheckpointKind::Scene => "scene",
        }
    }
}

/// A checkpoint read by [`open`].
#[derive(Debug, Clone)]
pub struct Opened<T> {
    /// The state.
    pub value: T,
    /// Whether its checksum was verified: `false` for a file of an earlier version, without
    /// envelope (its content is checked all the same, but an edit cannot be detected).
    pub verified: bool,
}

/// `x > 0` (false for NaN).
fn is_positive(x: f64) -> bool {
    x > 0.0
}

/// `x >= 0` (false for NaN).
fn is_non_negative(x: f64) -> bool {
    x >= 0.0
}

pub(crate) fn bad(m: String) -> DemError {
    DemError::Checkpoint(m)
}

/// `sha256:<hex>` of `bytes`.
fn checksum(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(7 + 64);
    s.push_str("sha256:");
    for b in digest {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// The checkpoint file of `payload` (see the module docs): JSON that restores it exactly.
pub fn seal<T: Serialize>(kind: CheckpointKind, payload: &T) -> Result<String> {
    let body = serde_json::to_string(payload).map_err(|e| bad(format!("writing the checkpoint: {e}")))?;
    Ok(format!(
        "{{\"format\":\"{FILE_FORMAT}\",\"kind\":\"{}\",\"checksum\":\"{}\",\"payload\":{body}}}",
        kind.name(),
        checksum(body.as_bytes())
    ))
}

/// The top level of a checkpoint file: an envelope, or (an earlier version) the payload itself.
#[derive(serde::Deserialize)]
struct Envelope<'a> {
    format: Option<String>,
    kind: Option<String>,
    checksum: Option<String>,
    #[serde(borrow)]
    payload: Option<&'a serde_json::value::RawValue>,
}

/// Reads a checkpoint file written by [`seal`] (or the bare payload of an earlier version, see
/// [`Opened::verified`]): refuses another kind or format, and content that does not match its
/// checksum. The state still has to be checked ([`validate_world`]; the library's run
/// functions do it).
pub fn open<T: DeserializeOwned>(kind: CheckpointKind, text: &str) -> Result<Opened<T>> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let env: Envelope<'_> =
        serde_json::from_str(text).map_err(|e| bad(format!("not a checkpoint (not the JSON of one: {e})")))?;
    let Some(payload) = env.payload else {
        let value = serde_json::from_str(text)
            .map_err(|e| bad(format!("not a {} checkpoint of this or an earlier version: {e}", kind.name())))?;
        return Ok(Opened { value, verified: false });
    };
    match env.format.as_deref() {
        Some(FILE_FORMAT) => {}
        f => {
            return Err(bad(format!(
                "not a checkpoint of this version (format '{}', expected '{FILE_FORMAT}')",
                f.unwrap_or("none")
            )));
        }
    }
    if env.kind.as_deref() != Some(kind.name()) {
        return Err(bad(format!(
            "a checkpoint of a {}, not of a {} (kind '{}')",
            env.kind.as_deref().unwrap_or("?"),
            kind.name(),
            env.kind.as_deref().unwrap_or("none")
        )));
    }
    let body = payload.get();
    let found = checksum(body.as_bytes());
    match env.checksum {
        Some(c) if c == found => {}
        c => {
            return Err(bad(format!(
                "the content does not match its checksum: the file was edited or damaged after it was written \
                 (checksum '{}', content {found}); write the checkpoint again",
                c.as_deref().unwrap_or("none")
            )));
        }
    }
    let value = serde_json::from_str(body).map_err(|e| bad(format!("the {} state: {e}", kind.name())))?;
    Ok(Opened { value, verified: true })
}

/// Checks a world restored from a checkpoint (see the module docs); the errors name the field
/// (`world.<field>`) and the index.
pub fn validate_world(w: &World) -> Result<()> {
    all_finite(w, "world")?;
    validate_world_at(w, "world")
}

/// [`validate_world`] without the finiteness of the floats, with the fields named `at.<field>`.
pub(crate) fn validate_world_at(w: &World, at: &str) -> Result<()> {
    let n = w.pos.len();
    let field = |f: &str| format!("{at}.{f}");
    let lengths = [
        ("vel", w.vel.len()),
        ("omega", w.omega.len()),
        ("radius", w.radius.len()),
        ("mass", w.mass.len()),
        ("material", w.material.len()),
        ("force", w.force.len()),
        ("torque", w.torque.len()),
        ("inertia", w.inertia.len()),
        ("vel_pred", w.vel_pred.len()),
        ("omega_pred", w.omega_pred.len()),
        ("wall_slots", w.wall_slots.len()),
    ];
    for (name, len) in lengths {
        if len != n {
            return Err(bad(format!("{} has {len} entries, {} {n}", field(name), field("pos"))));
        }
    }
    if n > u32::MAX as usize - 1 {
        return Err(bad(format!("{} has {n} particles, more than particle indices can name", field("pos"))));
    }
    let positive = |name: &str, v: &[f64]| -> Result<()> {
        match v.iter().position(|&x| !is_positive(x)) {
            Some(i) => Err(bad(format!("{}[{i}] is {}, not positive", field(name), v[i]))),
            None => Ok(()),
        }
    };
    positive("radius", &w.radius)?;
    positive("mass", &w.mass)?;
    positive("inertia", &w.inertia)?;

    // Time and counters.
    if !is_positive(w.dt) {
        return Err(bad(format!("{} is {:?} s: the time step must be positive", field("dt"), w.dt)));
    }
    if w.time < 0.0 {
        return Err(bad(format!("{} is {} s, before the start", field("time"), w.time)));
    }
    let expected = w.steps as f64 * w.dt;
    if (w.time - expected).abs() > 1e-6 * expected.max(w.time) + w.dt {
        return Err(bad(format!(
            "{} is {:?} s, but {} steps of {:?} s take {expected:?} s",
            field("time"),
            w.time,
            w.steps,
            w.dt
        )));
    }
    if w.totals.steps > w.steps {
        return Err(bad(format!(
            "{} is {}, more than the {} steps taken ({})",
            field("totals.steps"),
            w.totals.steps,
            w.steps,
            field("steps")
        )));
    }
    if !is_positive(w.max_overlap_fraction) {
        return Err(bad(format!("{} is {}, not positive", field("max_overlap_fraction"), w.max_overlap_fraction)));
    }
    let (skin, next_id) = w.skin_and_next_id();
    if skin < 0.0 {
        return Err(bad(format!("{} is {skin} m, below zero", field("skin"))));
    }

    // Ids: none or one per particle, unique, below the next id.
    if !w.id.is_empty() {
        if w.id.len() != n {
            return Err(bad(format!("{} has {} entries, {} {n}", field("id"), w.id.len(), field("pos"))));
        }
        let mut seen = std::collections::HashSet::with_capacity(n);
        for (i, &id) in w.id.iter().enumerate() {
            if id == u32::MAX || !seen.insert(id) {
                return Err(bad(format!("{}[{i}] = {id} is given twice or out of range", field("id"))));
            }
            if next_id != 0 && id >= next_id {
                return Err(bad(format!("{}[{i}] = {id} is not below {} ({next_id})", field("id"), field("next_id"))));
            }
        }
    }

    // Contact parameters and materials.
    check_params(&field("ball_ball"), &w.ball_ball)?;
    check_params(&field("ball_wall"), &w.ball_wall)?;
    let mut n_materials = None;
    if let Some(t) = &w.materials {
        let (m, pair, wall) = t.parts();
        if m == 0 || m > MAX_MATERIALS {
            return Err(bad(format!("{} is {m}: between 1 and {MAX_MATERIALS} materials", field("materials.n"))));
        }
        if pair.len() != m * m || wall.len() != m {
            return Err(bad(format!(
                "{} has {} entries and {} {}, but {} = {m} needs {} and {m}",
                field("materials.pair"),
                pair.len(),
                field("materials.wall"),
                wall.len(),
                field("materials.n"),
                m * m
            )));
        }
        for (k, p) in pair.iter().enumerate() {
            check_params(&format!("{}[{k}]", field("materials.pair")), p)?;
            let (i, j) = (k / m, k % m);
            if p != &pair[j * m + i] {
                return Err(bad(format!(
                    "{}: the entries of materials {i}-{j} and {j}-{i} differ",
                    field("materials.pair")
                )));
            }
        }
        for (k, p) in wall.iter().enumerate() {
            check_params(&format!("{}[{k}]", field("materials.wall")), p)?;
        }
        n_materials = Some(m);
    }
    if let Some(b) = &w.breakage {
        n_materials = Some(n_materials.map_or(b.spec.ores.len(), |m| m.min(b.spec.ores.len())));
    }
    if let Some(m) = n_materials
        && let Some(i) = w.material.iter().position(|&x| x as usize >= m)
    {
        return Err(bad(format!("{}[{i}] is {}, but there are {m} materials", field("material"), w.material[i])));
    }

    // Walls: the drum, the planes, the meshes, and the ids the wall slots may hold.
    if let Some(ds) = &w.drum {
        if ds.drum.lifters.len() > MAX_LIFTERS {
            return Err(bad(format!(
                "{} has {} bars, more than {MAX_LIFTERS}",
                field("drum.drum.lifters"),
                ds.drum.lifters.len()
            )));
        }
        ds.drum.validate().map_err(|e| bad(format!("{}: {e}", field("drum.drum"))))?;
    }
    for (k, p) in w.planes.iter().enumerate() {
        if (p.normal.length() - 1.0).abs() > 1e-9 {
            return Err(bad(format!("{}[{k}].normal has length {}, not 1", field("planes"), p.normal.length())));
        }
    }
    let spans = w.meshes.iter().try_fold(0u64, |s, m| s.checked_add(u64::from(m.mesh.id_span())));
    if spans.is_none_or(|s| s > u64::from(u32::MAX - 1 - crate::mesh::MESH_WALL_ID_BASE)) {
        return Err(bad(format!("{}: too many triangles for the wall ids", field("meshes"))));
    }
    let mesh_ids = mesh_wall_ids(&w.meshes);
    let wall_known = |id: u32| -> bool {
        let drum = w.drum.as_ref().is_some_and(|ds| {
            id == WALL_SHELL
                || id == WALL_END_Y0
                || id == WALL_END_YL
                || (lifter_wall_id(0)..lifter_wall_id(ds.drum.lifters.len())).contains(&id)
        });
        drum || (1000..1000 + w.planes.len() as u64).contains(&u64::from(id))
            || mesh_ids.iter().any(|r| r.contains(&id))
    };
    for (i, slots) in w.wall_slots.iter().enumerate() {
        for (s, slot) in slots.iter().enumerate() {
            if slot.wall_id == FREE {
                continue;
            }
            if !wall_known(slot.wall_id) {
                return Err(bad(format!(
                    "{}[{i}][{s}] is in contact with wall {}, which the world does not have",
                    field("wall_slots"),
                    slot.wall_id
                )));
            }
            if slots[..s].iter().any(|o| o.wall_id == slot.wall_id) {
                return Err(bad(format!("{}[{i}]: wall {} is held in two slots", field("wall_slots"), slot.wall_id)));
            }
        }
    }

    // The neighbour list and its contacts.
    if w.pair_contacts.len() != w.pairs.len() {
        return Err(bad(format!(
            "{} has {} entries, {} {}",
            field("pair_contacts"),
            w.pair_contacts.len(),
            field("pairs"),
            w.pairs.len()
        )));
    }
    for (k, &(i, j)) in w.pairs.iter().enumerate() {
        if !(i < j && (j as usize) < n) {
            return Err(bad(format!("{}[{k}] = ({i}, {j}): a pair of two particles i < j below {n}", field("pairs"))));
        }
        if k > 0 && w.pairs[k - 1] >= (i, j) {
            return Err(bad(format!("{}[{k}] = ({i}, {j}) is out of order or listed twice", field("pairs"))));
        }
    }
    let periodic = w.period_y().is_some();
    if !(w.pair_shift.is_empty() || periodic && w.pair_shift.len() == w.pairs.len()) {
        return Err(bad(format!(
            "{} has {} entries; it has one per pair ({} has {}) in a periodic drum, none otherwise",
            field("pair_shift"),
            w.pair_shift.len(),
            field("pairs"),
            w.pairs.len()
        )));
    }
    if !(w.ref_pos.is_empty() || w.ref_pos.len() == n) {
        return Err(bad(format!("{} has {} entries, {} {n}", field("ref_pos"), w.ref_pos.len(), field("pos"))));
    }

    // The shell histogram.
    if let Some(h) = &w.shell_histogram {
        let bins = h.bins().len();
        if !(3..=MAX_HISTOGRAM_BINS).contains(&bins) {
            return Err(bad(format!("{} has {bins} bins: 3 to {MAX_HISTOGRAM_BINS}", field("shell_histogram"))));
        }
    }

    // Breakage.
    if let Some(b) = &w.breakage {
        let at = |f: &str| field(&format!("breakage.{f}"));
        let m = b.spec.ores.len();
        if m == 0 || m > MAX_MATERIALS {
            return Err(bad(format!("{} has {m} materials: 1 to {MAX_MATERIALS}", at("spec.ores"))));
        }
        if b.spec.classes_per_octave > MAX_CLASSES_PER_OCTAVE {
            return Err(bad(format!(
                "{} is {}, more than {MAX_CLASSES_PER_OCTAVE}",
                at("spec.classes_per_octave"),
                b.spec.classes_per_octave
            )));
        }
        if b.spec.placement_tries > MAX_PLACEMENT_TRIES {
            return Err(bad(format!(
                "{} is {}, more than {MAX_PLACEMENT_TRIES}",
                at("spec.placement_tries"),
                b.spec.placement_tries
            )));
        }
        b.spec.validate(m).map_err(|e| bad(format!("{}: {e}", at("spec"))))?;
        let lengths = [
            ("strength", b.strength.len()),
            ("id", b.id.len()),
            ("episode_j", b.episode_j.len()),
            ("loaded", b.loaded.len()),
        ];
        for (name, len) in lengths {
            if len != n {
                return Err(bad(format!("{} has {len} entries, {} {n}", at(name), field("pos"))));
            }
        }
        let mut seen = std::collections::HashSet::with_capacity(n);
        for (i, &id) in b.id.iter().enumerate() {
            if id >= b.next_id || !seen.insert(id) {
                return Err(bad(format!(
                    "{}[{i}] = {id} is given twice or not below {} ({})",
                    at("id"),
                    at("next_id"),
                    b.next_id
                )));
            }
        }
        for (i, s) in b.strength.iter().enumerate() {
            let breakable = b.spec.ores[w.material[i] as usize].is_some();
            if s.is_some() != breakable {
                return Err(bad(format!(
                    "{}[{i}] is {}, but its material {} is {}",
                    at("strength"),
                    if s.is_some() { "set" } else { "none" },
                    w.material[i],
                    if breakable { "breakable" } else { "not breakable" }
                )));
            }
            if let Some(s) = s
                && !(s.fracture_energy_j_kg > 0.0 && s.fracture_energy_j_kg <= s.initial_fracture_energy_j_kg)
            {
                return Err(bad(format!(
                    "{}[{i}]: fracture energy {} J/kg, not in (0, its initial {}]",
                    at("strength"),
                    s.fracture_energy_j_kg,
                    s.initial_fracture_energy_j_kg
                )));
            }
        }
        if let Some(i) = b.episode_j.iter().position(|&e| e < 0.0) {
            return Err(bad(format!("{}[{i}] is {} J, below zero", at("episode_j"), b.episode_j[i])));
        }
        if let Some((k, &(i, _))) = b.pending.iter().enumerate().find(|(_, p)| p.0 as usize >= n) {
            return Err(bad(format!("{}[{k}] names particle {i}, beyond the {n} particles", at("pending"))));
        }
        if let Some(&(i, j)) = b.excluded.iter().find(|&&(i, j)| !(i < j && (j as usize) < n)) {
            return Err(bad(format!(
                "{} holds the pair ({i}, {j}): a pair of two particles i < j below {n}",
                at("excluded")
            )));
        }
        for (k, r) in b.records.iter().enumerate() {
            if r.material as usize >= m || r.particle_id >= b.next_id {
                return Err(bad(format!(
                    "{}[{k}] names material {} and particle id {}: beyond the {m} materials or {} ({})",
                    at("records"),
                    r.material,
                    r.particle_id,
                    at("next_id"),
                    b.next_id
                )));
            }
        }
    }
    Ok(())
}

/// Checks one entry of the contact parameters.
fn check_params(at: &str, p: &crate::contact::PairParams) -> Result<()> {
    let fail = |what: &str, v: f64| Err(bad(format!("{at}.{what} is {v}, out of range")));
    if !is_positive(p.e_star) {
        return fail("e_star", p.e_star);
    }
    if !is_positive(p.g_star) {
        return fail("g_star", p.g_star);
    }
    if !(p.beta > -1.0 && p.beta <= 0.0) {
        return fail("beta", p.beta);
    }
    if !is_non_negative(p.mu_s) {
        return fail("mu_s", p.mu_s);
    }
    if !is_non_negative(p.mu_r) {
        return fail("mu_r", p.mu_r);
    }
    if let crate::contact::NormalModel::LinearSpringDashpot { kn_n_per_m, kt_n_per_m } = p.normal {
        if !is_positive(kn_n_per_m) {
            return fail("normal.kn_n_per_m", kn_n_per_m);
        }
        if !is_non_negative(kt_n_per_m) {
            return fail("normal.kt_n_per_m", kt_n_per_m);
        }
    }
    Ok(())
}

/// Fails on the first float of `value` that is not finite, naming its path (`at.field[index]`).
pub(crate) fn all_finite<T: Serialize>(value: &T, at: &str) -> Result<()> {
    let mut path = Vec::new();
    if !at.is_empty() {
        path.push(Seg::Field(at.to_string()));
    }
    value.serialize(Finite { path: &mut path }).map(|_| ()).map_err(|e| bad(e.0))
}

/// One step of the path to a value.
enum Seg {
    Field(String),
    Index(usize),
}

fn path_string(path: &[Seg]) -> String {
    let mut s = String::new();
    for p in path {
        match p {
            Seg::Field(f) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(f);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The error of [`Finite`]: the message naming the non-finite value.
#[derive(Debug)]
struct NotFinite(String);

impl std::fmt::Display for NotFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotFinite {}

impl ser::Error for NotFinite {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        NotFinite(msg.to_string())
    }
}

/// A serializer that only visits the values, and fails at the first float that is not finite:
/// every float of a serialisable state is checked, private fields included, with its path.
struct Finite<'a> {
    path: &'a mut Vec<Seg>,
}

impl Finite<'_> {
    fn float(self, v: f64) -> std::result::Result<(), NotFinite> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(NotFinite(format!("{} is {v}, not a finite number", path_string(self.path))))
        }
    }
}

/// A compound value (sequence, tuple, map or struct) being visited.
struct Compound<'a> {
    path: &'a mut Vec<Seg>,
    index: usize,
}

impl Compound<'_> {
    fn element<T: ?Sized + Serialize>(&mut self, value: &T) -> std::result::Result<(), NotFinite> {
        self.path.push(Seg::Index(self.index));
        self.index += 1;
        let r = value.serialize(Finite { path: self.path });
        self.path.pop();
        r
    }

    fn field<T: ?Sized + Serialize>(&mut self, key: &str, value: &T) -> std::result::Result<(), NotFinite> {
        self.path.push(Seg::Field(key.to_string()));
        let r = value.serialize(Finite { path: self.path });
        self.path.pop();
        r
    }
}

type Res = std::result::Result<(), NotFinite>;

impl<'a> ser::Serializer for Finite<'a> {
    type Ok = ();
    type Error = NotFinite;
    type SerializeSeq = Compound<'a>;
    type SerializeTuple = Compound<'a>;
    type SerializeTupleStruct = Compound<'a>;
    type SerializeTupleVariant = Compound<'a>;
    type SerializeMap = Compound<'a>;
    type SerializeStruct = Compound<'a>;
    type SerializeStructVariant = Compound<'a>;

    fn serialize_bool(self, _: bool) -> Res {
        Ok(())
    }
    fn serialize_i8(self, _: i8) -> Res {
        Ok(())
    }
    fn serialize_i16(self, _: i16) -> Res {
        Ok(())
    }
    fn serialize_i32(self, _: i32) -> Res {
        Ok(())
    }
    fn serialize_i64(self, _: i64) -> Res {
        Ok(())
    }
    fn serialize_u8(self, _: u8) -> Res {
        Ok(())
    }
    fn serialize_u16(self, _: u16) -> Res {
        Ok(())
    }
    fn serialize_u32(self, _: u32) -> Res {
        Ok(())
    }
    fn serialize_u64(self, _: u64) -> Res {
        Ok(())
    }
    fn serialize_f32(self, v: f32) -> Res {
        self.float(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Res {
        self.float(v)
    }
    fn serialize_char(self, _: char) -> Res {
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Res {
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Res {
        Ok(())
    }
    fn serialize_none(self) -> Res {
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Res {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Res {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Res {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Res {
        Ok(())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, value: &T) -> Res {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Res {
        Compound { path: self.path, index: 0 }.field(variant, value)
    }
    fn serialize_seq(self, _: Option<usize>) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_tuple(self, _: usize) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_map(self, _: Option<usize>) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> std::result::Result<Compound<'a>, NotFinite> {
        Ok(Compound { path: self.path, index: 0 })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> std::result::Result<Compound<'a>, NotFinite> {
        self.path.push(Seg::Field(variant.to_string()));
        Ok(Compound { path: self.path, index: usize::MAX })
    }
}

/// The compounds whose elements are visited in order (sequences and tuples of every kind).
macro_rules! elements {
    ($($trait:ident :: $method:ident),*) => {$(
        impl ser::$trait for Compound<'_> {
            type Ok = ();
            type Error = NotFinite;
            fn $method<T: ?Sized + Serialize>(&mut self, value: &T) -> Res {
                self.element(value)
            }
            fn end(self) -> Res {
                Ok(())
            }
        }
    )*};
}

elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

impl ser::SerializeMap for Compound<'_> {
    type Ok = ();
    type Error = NotFinite;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, key: &T) -> Res {
        key.serialize(Finite { path: self.path })
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, value: &T) -> Res {
        self.element(value)
    }
    fn end(self) -> Res {
        Ok(())
    }
}

impl ser::SerializeStruct for Compound<'_> {
    type Ok = ();
    type Error = NotFinite;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, value: &T) -> Res {
        self.field(key, value)
    }
    fn end(self) -> Res {
        Ok(())
    }
}

impl ser::SerializeStructVariant for Compound<'_> {
    type Ok = ();
    type Error = NotFinite;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, value: &T) -> Res {
        self.field(key, value)
    }
    fn end(self) -> Res {
        // The variant's name, pushed by `serialize_struct_variant`.
        if self.index == usize::MAX {
            self.path.pop();
        }
        Ok(())
    }
}
