"""Synthetic data: rendered stacked-cable scenes with COCO instances and structure ground truth."""

from cablesort.dataset.coco import encode_mask
from cablesort.dataset.groundtruth import Centerline, Crossing, centerline, find_crossings
from cablesort.dataset.sample import Sample, coco_annotations, gt_record, render_sample
from cablesort.dataset.writer import (
    SPLITS,
    DatasetReport,
    merge_annotations,
    split_seeds,
    write_dataset,
)

__all__ = [
    "SPLITS",
    "Centerline",
    "Crossing",
    "DatasetReport",
    "Sample",
    "centerline",
    "coco_annotations",
    "encode_mask",
    "find_crossings",
    "gt_record",
    "merge_annotations",
    "render_sample",
    "split_seeds",
    "write_dataset",
]
