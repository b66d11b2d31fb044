//! One way to say that a configuration field is out of range, shared by
//! every section's `validate()` (sim, filter, learn, dp, gp, ...), so that
//! every refusal names the field by its dotted path, its value and what a
//! valid value looks like.

use std::borrow::Cow;

/// A configuration field whose value cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{section}.{field} = {} is invalid: {requirement}", readable_number(*.value))]
pub struct FieldError {
    /// The section, as in the TOML file (`sim`, `learn`, `gp`, ...).
    pub section: &'static str,
    /// The field's path below the section (`hull.length_m`).
    pub field: &'static str,
    /// The offending value (counts and flags as numbers).
    pub value: f64,
    /// What a valid value looks like.
    pub requirement: Cow<'static, str>,
}

/// The checks of one configuration section.
///
/// ```
/// use blimp_core::Fields;
///
/// let fields = Fields::section("learn");
/// assert!(fields.require("gamma", 0.9, 0.9 < 1.0, "must be in (0, 1)").is_ok());
/// let error = fields.require("gamma", f64::NAN, true, "must be in (0, 1)").unwrap_err();
/// assert_eq!(error.to_string(), "learn.gamma = NaN is invalid: must be in (0, 1)");
/// let huge = fields.require("gamma", 1e308, false, "must be in (0, 1)").unwrap_err();
/// assert_eq!(huge.to_string(), "learn.gamma = 1e308 is invalid: must be in (0, 1)");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fields {
    section: &'static str,
}

impl Fields {
    /// The checks of `section`.
    pub const fn section(section: &'static str) -> Fields {
        Fields { section }
    }

    /// `Ok` if `value` is finite and `ok` holds; otherwise the error naming
    /// `field`, its value and `requirement`.
    pub fn require(
        &self,
        field: &'static str,
        value: f64,
        ok: bool,
        requirement: &'static str,
    ) -> Result<(), FieldError> {
        if value.is_finite() && ok {
            Ok(())
        } else {
            Err(self.invalid(field, value, requirement))
        }
    }

    /// The error for `field`, whatever its value (for checks across fields,
    /// or a requirement computed from other fields).
    pub fn invalid(
        &self,
        field: &'static str,
        value: f64,
        requirement: impl Into<Cow<'static, str>>,
    ) -> FieldError {
        FieldError {
            section: self.section,
            field,
            value,
            requirement: requirement.into(),
        }
    }
}

/// A configuration section that tells the documentation of its fields, for
/// `blimp config` and for messages. The text is the field's doc comment, so
/// it lives beside the field and cannot drift from it.
pub trait FieldDocs {
    /// The doc comment of the field at `path` below this section
    /// (`length_m`, or `hull.length_m` into a subsection), lines joined by
    /// `\n`; `None` if there is no such field.
    fn field_doc(path: &str) -> Option<&'static str>;
}

/// Implement [`FieldDocs`] for configuration sections without subsections
/// from their doc comments: each type must derive `documented::DocumentedFields`
/// (so an undocumented field does not compile), and the calling crate must
/// depend on `documented`.
#[macro_export]
macro_rules! field_docs_from_doc_comments {
    ($($section:ty),+ $(,)?) => {
        $(
            impl $crate::FieldDocs for $section {
                fn field_doc(path: &str) -> Option<&'static str> {
                    <$section as documented::DocumentedFields>::get_field_docs(path).ok()
                }
            }
        )+
    };
}

/// A value as a person reads it: in full when it is of everyday size (or
/// a count, up to 16 digits), else in scientific notation (1e308 is not 309
/// digits).
pub fn readable_number(value: f64) -> String {
    let magnitude = value.abs();
    let count = value.fract() == 0.0 && magnitude < 1e16;
    if value == 0.0 || !value.is_finite() || count || (1e-4..1e9).contains(&magnitude) {
        value.to_string()
    } else {
        format!("{value:e}")
    }
}
