"""lerobot 0.4.4's episode writer without its round trip through image files.

LeRobotDataset.add_frame hands each image to an image writer, which saves it as a PNG file; at
save_episode the statistics read the files back, and _save_episode_data builds a `datasets.Dataset`
of the file paths (hashing it for a fingerprint) and reads every file again to embed its bytes. For
our short episodes (random driving ends every 4 m: 8 frames) that was most of the recorder's time
(docs/quick_experiments.md, benchmarks/README.md: collect_speed).

InMemoryImagesDataset keeps each image in memory (image_stats.IN_MEMORY, by the path lerobot gave
it) and writes the episode's parquet rows from a pyarrow table built directly: the PNGs encoded by
OpenCV on a thread pool, the columns typed by the dataset's own Hugging Face features, so the file
has the schema and metadata lerobot's own writer gives it. Everything else (chunk and file
indices, episode metadata, finalize, resuming) is lerobot's. _save_episode_data below is lerobot
0.4.4's, with its first three lines replaced; requirements.txt pins that version, and
tests/test_lerobot_dataset.py checks the rows against lerobot's own writer. The price: a stretch's
images are held in memory (55 KB a frame) until its episode is written, where lerobot held them in
files; the recorder holds a stretch's frames until then anyway (its `unfinished/` segments).
"""

import os
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import get_file_size_in_mb, update_chunk_file_indices

from . import image_stats

# zlib level of the PNGs. lerobot writes "image" features at 6; 1 encodes these frames 2.1x faster
# (1.2 ms a frame against 2.6 on an AMD EPYC) for files 20% larger, and decodes to the same pixels.
PNG_LEVEL = 1


def png(image: np.ndarray) -> bytes:
    """(H, W, 3) uint8 RGB -> PNG bytes (lossless: PIL decodes the same pixels)."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()


def column(values, arrow_type: pa.DataType) -> pa.Array:
    """One episode column as the Hugging Face feature's arrow type (scalars, fixed-size lists)."""
    if pa.types.is_fixed_size_list(arrow_type):
        flat = np.asarray(values).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, arrow_type.value_type), arrow_type.list_size)
    return pa.array(np.asarray(values).reshape(-1), arrow_type)


class InMemoryImagesDataset(LeRobotDataset):
    """A LeRobotDataset for writing whose images never touch the disk as files (see the module)."""

    _encoder = ThreadPoolExecutor(max_workers=min(2, os.cpu_count() or 1))  # cv2 releases the GIL

    def _save_image(self, image, fpath, compress_level: int = 1) -> None:
        image_stats.IN_MEMORY[str(fpath)] = np.asarray(image)

    def episode_table(self, ep_dict: dict) -> pa.Table:
        schema = self.hf_features.arrow_schema
        columns = {}
        for name in schema.names:
            if self.features.get(name, {}).get("dtype") == "image":
                paths = ep_dict[name]
                pngs = list(self._encoder.map(png, [image_stats.IN_MEMORY.pop(p) for p in paths]))
                columns[name] = pa.array([{"bytes": b, "path": os.path.basename(p)} for b, p in zip(pngs, paths)],
                                         schema.field(name).type)
            else:
                columns[name] = column(ep_dict[name], schema.field(name).type)
        return pa.Table.from_arrays(list(columns.values()), schema=schema)

    def _save_episode_data(self, episode_buffer: dict) -> dict:
        ep_dict = {key: episode_buffer[key] for key in self.hf_features}
        table = self.episode_table(ep_dict)  # lerobot: datasets.Dataset.from_dict, embed_images
        ep_num_frames = len(table)

        if self.latest_episode is None:
            chunk_idx, file_idx = 0, 0
            global_frame_index = 0
            self._current_file_start_frame = 0
            if self.meta.episodes is not None and len(self.meta.episodes) > 0:  # resuming
                latest_ep = self.meta.episodes[-1]
                global_frame_index = latest_ep["dataset_to_index"]
                chunk_idx = latest_ep["data/chunk_index"]
                file_idx = latest_ep["data/file_index"]
                chunk_idx, file_idx = update_chunk_file_indices(chunk_idx, file_idx, self.meta.chunks_size)
                self._current_file_start_frame = global_frame_index
        else:
            latest_ep = self.latest_episode
            chunk_idx = latest_ep["data/chunk_index"]
            file_idx = latest_ep["data/file_index"]
            global_frame_index = latest_ep["index"][-1] + 1
            latest_path = self.root / self.meta.data_path.format(chunk_index=chunk_idx, file_index=file_idx)
            latest_size_in_mb = get_file_size_in_mb(latest_path)
            frames_in_current_file = global_frame_index - self._current_file_start_frame
            av_size_per_frame = latest_size_in_mb / frames_in_current_file if frames_in_current_file > 0 else 0
            if (latest_size_in_mb + av_size_per_frame * ep_num_frames >= self.meta.data_files_size_in_mb
                    or self._writer_closed_for_reading):
                chunk_idx, file_idx = update_chunk_file_indices(chunk_idx, file_idx, self.meta.chunks_size)
                self._close_writer()
                self._writer_closed_for_reading = False
                self._current_file_start_frame = global_frame_index

        ep_dict["data/chunk_index"] = chunk_idx
        ep_dict["data/file_index"] = file_idx
        path = self.root / self.meta.data_path.format(chunk_index=chunk_idx, file_index=file_idx)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not self.writer:
            self.writer = pq.ParquetWriter(path, schema=table.schema, compression="snappy", use_dictionary=True)
        self.writer.write_table(table)

        metadata = {
            "data/chunk_index": chunk_idx,
            "data/file_index": file_idx,
            "dataset_from_index": global_frame_index,
            "dataset_to_index": global_frame_index + ep_num_frames,
        }
        self.latest_episode = {**ep_dict, **metadata}
        self._lazy_loading = True
        self._recorded_frames += ep_num_frames
        return metadata
