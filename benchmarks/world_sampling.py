"""Variance of the node group's world sampling (docs/shading.md, *Scene lighting*), in numpy.

    .venv/bin/python benchmarks/world_sampling.py [ENVMAP] [--samples 100000]

For a Lambertian plane facing +Z under ENVMAP (default ../shared/envmaps/grace.hdr, else
Blender's ``forest`` box-downsampled to 256 × 128) it prints the mean and the relative standard
deviation of one shading sample's world estimate (M stratified slots) for the pool of
``nodes.world_pool`` (one entry per cell plus ``extra`` × T by energy; both shaders draw from it,
N = 4T) and, for comparison, uniform sampling inside equal-energy median-cut regions (the OSL
shader's world sampling before).  Visibility and the BRDF are left out.
"""

import argparse
import os

import numpy as np

from brdf_slices.core import envmap


def pool_estimates(env, n, slots, extra, rng):
    h, w = env.shape
    lum = env.pixels.astype(np.float64) @ envmap.LUMINANCE
    omega = envmap.equirect_solid_angles(h, w)
    energy = (lum * omega[:, None]).ravel()
    order = np.concatenate([(np.arange(r0, r1)[:, None] * w + np.arange(c0, c1)[None, :]).ravel()
                            for r0, r1, c0, c1 in envmap.median_cut_regions(env, 64)])
    quota = energy[order] / energy.sum() * (extra * h * w)
    add = np.floor(quota).astype(np.int64)
    add[np.argsort(-(quota - add))[:extra * h * w - int(add.sum())]] += 1
    counts = np.zeros(h * w, np.int64)
    counts[order] = add + 1
    pool = np.repeat(order, counts[order])
    density = counts.reshape(h, w) / (pool.size * omega[:, None])
    total = np.zeros(n)
    for m in range(slots):
        idx = pool[np.minimum(((m + rng.random(n)) * pool.size / slots).astype(np.int64), pool.size - 1)]
        row, col = idx // w, idx % w
        z = np.cos((row + 1) * np.pi / h) + rng.random(n) * (np.cos(row * np.pi / h) - np.cos((row + 1) * np.pi / h))
        u = (col + rng.random(n)) / w
        r = np.clip((np.arccos(z) / np.pi * h).astype(np.int64), 0, h - 1)
        c = np.clip((u * w).astype(np.int64), 0, w - 1)
        total += lum[r, c] * np.maximum(z, 0.0) / density[r, c] / slots
    return total


def region_estimates(env, n, slots, k, rng):
    h, w = env.shape
    lum = env.pixels.astype(np.float64) @ envmap.LUMINANCE
    regions = np.array(envmap.median_cut_regions(env, k))
    total = np.zeros(n)
    for m in range(slots):
        r = regions[np.minimum(np.floor((m + rng.random(n)) * len(regions) / slots).astype(np.int64),
                               len(regions) - 1)]
        z0, z1 = np.cos(r[:, 1] * np.pi / h), np.cos(r[:, 0] * np.pi / h)
        z = z0 + rng.random(n) * (z1 - z0)
        u = (r[:, 2] + rng.random(n) * (r[:, 3] - r[:, 2])) / w
        row = np.clip((np.arccos(z) / np.pi * h).astype(np.int64), 0, h - 1)
        col = np.clip((u * w).astype(np.int64), 0, w - 1)
        solid = 2 * np.pi * (r[:, 3] - r[:, 2]) / w * (z1 - z0)
        total += lum[row, col] * np.maximum(z, 0.0) * solid * len(regions) / slots
    return total


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
    grace = os.path.join(os.path.dirname(here), "shared", "envmaps", "grace.hdr")
    parser.add_argument("envmap", nargs="?", default=grace if os.path.isfile(grace) else "forest")
    parser.add_argument("--samples", type=int, default=100000)
    args = parser.parse_args()
    env = envmap.load_envmap(args.envmap).downsample(256)
    h, w = env.shape
    d = envmap.equirect_directions(h, w)
    lum = env.pixels.astype(np.float64) @ envmap.LUMINANCE
    exact = float((lum * np.maximum(d[..., 2], 0) * envmap.equirect_solid_angles(h, w)[:, None]).sum())
    print(f"{env.name} {w}x{h}: exact {exact:.5f}")
    rng = np.random.default_rng(0)
    for slots in (4, 8, 16):
        for extra in (1, 3):
            x = pool_estimates(env, args.samples, slots, extra, rng)
            print(f"pool N={extra + 1}T, {slots:2d} slots: mean {x.mean():.5f}  relative std {x.std() / x.mean():.3f}")
        x = region_estimates(env, args.samples, slots, 256, rng)
        print(f"uniform in 256 median-cut regions, {slots:2d} slots: mean {x.mean():.5f}  "
              f"relative std {x.std() / x.mean():.3f}")


if __name__ == "__main__":
    main()
