//! Cooperative localization.
