//! brickcast-io's integration tests, one binary (one link of the crate and
//! its DICOM stack instead of four): each module is one concern, as the
//! files were before.
//!
//! * [`formats`]: raw, NRRD and PNG on files made here, bad input of every
//!   kind, the fetched sample data when present;
//! * [`dicom`]: DICOM series on real data (LIDC-IDRI-0001, pydicom's test
//!   files) against pydicom's values, and hand-made bad series;
//! * [`nifti_mhd`]: NIfTI and MetaImage, the cross-format check (one CT in
//!   every format loads to the same voxels and geometry);
//! * [`nifti2`]: NIfTI-2 files written by nibabel, and bad NIfTI-2 headers;
//! * [`seg`]: DICOM SEG objects made here, as label maps, and lying ones;
//! * [`support`]: deterministic byte-level mutation, shared by the above.
//!
//! `cargo test -p brickcast-io --test it dicom::` runs one module.

mod dicom;
mod formats;
mod labels;
mod nifti2;
mod nifti_mhd;
mod seg;
mod support;
