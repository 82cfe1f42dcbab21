#pragma once
// Files that go with a label map: ITK-SNAP's label description file and overlay pictures.
#include <string>

#include "hand/io/image.h"
#include "hand/io/volume.h"
#include "hand/rig/skeleton.h"

namespace hand::seg {

/// A distinct colour per label (golden-ratio hues), the same in every picture and file.
void label_colour(int label, unsigned char rgb[3]);

/// ITK-SNAP label description file: one line per bone ("IDX R G B A VIS MSH "LABEL""),
/// plus 0 "Clear Label" and 1 "background".
void write_itksnap_labels(const std::string& path, const rig::Skeleton& skeleton);

/// Three orthogonal slices through the centre of label `label` (axial, coronal, sagittal
/// in grid axes), the MRI in grey with every label blended in its colour (its own label
/// stronger). Empty image when the label is absent.
io::Image label_overlay(const Volume& mri, const Volume& labels, int label);

}  // namespace hand::seg
