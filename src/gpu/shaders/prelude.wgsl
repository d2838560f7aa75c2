// The bindings pass1.wgsl and pass2.wgsl share, prepended to each by src/gpu/mod.rs (WGSL has
// no includes): the receiver points, the CPU's tile bins and the counters. Binding 0 (each
// pass's uniform), 2 (quads or wedges) and 5 (the V-buffer, written by pass 1, read by pass 2)
// are the passes' own.

// Receiver points in tile-major order: xyz world position, w = 1 where a surface is hit.
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
// Tile t's quads or wedges are items[offsets[t] .. offsets[t + 1]] (`Bins`, in the CPU's order).
@group(0) @binding(3) var<storage, read> offsets: array<u32>;
@group(0) @binding(4) var<storage, read> items: array<u32>;
@group(0) @binding(6) var<storage, read_write> counters: array<atomic<u32>, 4>;

