#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "hand/io/volume.h"

namespace hand::io {

/// Options for formats that carry no geometry (2D slice stacks).
struct VolumeReadOptions {
  Eigen::Vector3d stack_spacing{1, 1, 1};  ///< mm: in-plane x, y and slice distance
  Eigen::Vector3d stack_origin{0, 0, 0};   ///< mm: world position of the first voxel
};

/// Reads a volume, the format chosen by extension:
///   .nii .nii.gz   NIfTI-1 (reference nifti1_io); world from the sform when its code > 0,
///                  else the qform, else pixdim only
///   .mha .mhd      MetaImage (LPS on disk, converted to RAS)
///   .vti           VTK XML image data (origin, spacing, direction)
///   .nrrd .nhdr    NRRD (space directions and origin honoured; LPS converted to RAS)
///   a folder or .tif/.tiff/.png  2D slices (sorted by name) through OpenImageIO, geometry
///                  from `options`; a single multi-page TIFF is a stack too
///                  Slices: pixel (column c, row r) of slice s is voxel (i, j, k) = (c, r, s);
///                  row 0 is the top row, so j grows downwards in the picture; direction is the
///                  identity. Names sort naturally (slice2 before slice10). All slices must have
///                  the same size. Integer pixels keep their values (16-bit stays 0..65535);
///                  colour becomes Rec. 709 luminance (then VoxelKind::Intensity); alpha is
///                  ignored.
/// Integer data types give VoxelKind::Label, floating types VoxelKind::Intensity (so an
/// integer-typed MRI scan reads as Label; NIfTI integers scaled to non-integers: Intensity).
/// Throws hand::Error naming the file and the problem (missing, empty, truncated, bad
/// magic, unsupported type). NaN voxels are read as they are; stages that cannot use them
/// reject them.
Volume read_volume(const std::string& path, const VolumeReadOptions& options = {});

/// Writes .nii/.nii.gz (sform and qform both set to the same affine, codes "scanner"),
/// .mha/.mhd, .vti or .nrrd (gzip, LPS space directions and origin, as 3D Slicer writes),
/// through a staged temporary file. Labels are written as the smallest
/// integer type that holds them, intensities as float32. Throws hand::Error.
void write_volume(const std::string& path, const Volume& volume);

/// True when the path's extension is one read_volume understands (folders not included).
bool is_volume_path(const std::string& path);

/// A 3D Slicer segmentation file (.seg.nrrd): its label layers (a 3D file's one volume, or a
/// 4D file's list of them: segments that overlap lie in different layers) and its segments
/// as Slicer names them (the SegmentN_ID, _Name, _Layer and _LabelValue key/value pairs).
struct SlicerSegmentation {
  struct Segment {
    std::string id, name;  ///< SegmentN_ID (e.g. "Segment_1"), SegmentN_Name (e.g. "mc1")
    int layer = 0;         ///< index into layers
    int label = 1;         ///< its voxels' value in that layer
  };
  std::vector<Volume> layers;
  std::vector<Segment> segments;
};

/// True for a NRRD file (.nrrd, .seg.nrrd, .nhdr) whose header names segments as 3D Slicer
/// does (Segment0_Name or Segment0_ID): Slicer's label values are its own, not bone ids.
/// Reads only the header; throws hand::Error for an unreadable NRRD.
bool is_slicer_segmentation(const std::string& path);
/// Reads a .seg.nrrd. Files of Slicer before 4.11, without _Layer and _LabelValue, hold one
/// segment per layer with the value 1. Throws hand::Error naming the file: not NRRD, no
/// segments, a segment's layer out of range, a label that is not a positive integer.
SlicerSegmentation read_slicer_segmentation(const std::string& path);

}  // namespace hand::io
