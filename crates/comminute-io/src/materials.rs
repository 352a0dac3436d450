//! The material library of a run: the six built-in materials of de Carvalho & Tavares (2013)
//! and the materials of TOML files (the command line's `--materials FILE`, a configuration's
//! own `material_file`), searched in one order: the files last added first, then the built-in
//! library. Every command and configuration reader that names a material looks it up here; the
//! library is built once by the caller and passed to whoever needs it.
//!
//! ```
//! use comminute_io::materials::MaterialLibrary;
//! let lib = MaterialLibrary::builtin();
//! assert_eq!(lib.get("copper_ore").unwrap().name, "copper_ore");
//! assert!(lib.get("unobtainium").unwrap_err().to_string().contains("built-in materials"));
//! assert_eq!(lib.all().len(), 6);
//! ```

use std::path::{Path, PathBuf};

use comminute_core::{CoreError, Material};

use crate::error::IoError;

/// The materials a run may name (see the module's documentation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MaterialLibrary {
    /// The files' materials, in the order they were added (the last is searched first).
    files: Vec<(PathBuf, Vec<Material>)>,
}

impl MaterialLibrary {
    /// The built-in materials only.
    pub fn builtin() -> Self {
        Self::default()
    }

    /// The built-in materials and, when given, those of the file `path` (`--materials`),
    /// which are searched first.
    pub fn with_user_file(path: Option<&Path>) -> Result<Self, IoError> {
        let lib = Self::builtin();
        match path {
            Some(p) => lib.with_file(p),
            None => Ok(lib),
        }
    }

    /// This library with the materials of the file `path` searched before its own (a
    /// configuration's `material_file`, resolved against the configuration's folder).
    pub fn with_file(&self, path: &Path) -> Result<Self, IoError> {
        let materials = crate::material_toml::read_materials(path)?;
        Ok(self.with_materials(path, materials))
    }

    /// This library with `materials` (read from `path`, which names them in errors) searched
    /// before its own.
    pub fn with_materials(&self, path: &Path, materials: Vec<Material>) -> Self {
        let mut files = self.files.clone();
        files.push((path.to_path_buf(), materials));
        Self { files }
    }

    /// The material `name`: the first of that exact name in the files (the last added first),
    /// else the built-in material of that name (which also accepts `Copper ore`,
    /// `copper-ore`). The error says where it was looked for.
    pub fn get(&self, name: &str) -> Result<Material, CoreError> {
        for (_, list) in self.files.iter().rev() {
            if let Some(m) = list.iter().find(|m| m.name == name) {
                return Ok(m.clone());
            }
        }
        comminute_core::material::builtin_material(name).map_err(|e| {
            let searched: Vec<String> = self
                .files
                .iter()
                .rev()
                .map(|(p, list)| {
                    let names: Vec<&str> = list.iter().map(|m| m.name.as_str()).collect();
                    format!("{} (it defines: {})", p.display(), names.join(", "))
                })
                .collect();
            if searched.is_empty() {
                e
            } else {
                CoreError::NotFound(format!("{e}; not in {} either", searched.join(", nor in ")))
            }
        })
    }

    /// Every material: the built-in ones, then those of the files in the order they were added.
    pub fn all(&self) -> Vec<Material> {
        let mut all = comminute_core::material::builtin_materials();
        for (_, list) in &self.files {
            all.extend(list.iter().cloned());
        }
        all
    }

    /// The materials of the files (not the built-in ones), in the order searched.
    pub fn user(&self) -> Vec<Material> {
        self.files.iter().rev().flat_map(|(_, list)| list.iter().cloned()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn renamed(name: &str, e_inf: f64) -> Material {
        let mut m = comminute_core::material::builtin_material("copper_ore").unwrap();
        m.name = name.into();
        m.e_inf_j_kg = e_inf;
        m
    }

    #[test]
    fn files_are_searched_last_added_first_then_the_built_in_library() {
        let user = MaterialLibrary::builtin().with_materials(Path::new("user.toml"), vec![renamed("ore", 1.0)]);
        let config = user.with_materials(Path::new("cfg.toml"), vec![renamed("ore", 2.0), renamed("copper_ore", 3.0)]);
        assert_eq!(user.get("ore").unwrap().e_inf_j_kg, 1.0);
        assert_eq!(config.get("ore").unwrap().e_inf_j_kg, 2.0);
        assert_eq!(config.get("copper_ore").unwrap().e_inf_j_kg, 3.0);
        let builtin = comminute_core::material::builtin_material("copper_ore").unwrap();
        assert_eq!(user.get("copper_ore").unwrap(), builtin);
        assert_eq!(user.get("Copper ore").unwrap(), builtin);
        let e = config.get("slag").unwrap_err().to_string();
        assert!(
            e.contains("'slag'") && e.contains("cfg.toml (it defines: ore, copper_ore)") && e.contains("user.toml"),
            "{e}"
        );
        assert_eq!(config.all().len(), 6 + 3);
        assert_eq!(config.user().iter().map(|m| m.e_inf_j_kg).collect::<Vec<_>>(), [2.0, 3.0, 1.0]);
    }
}
