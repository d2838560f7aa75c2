//! GPU depth pass: takes a scene and its [`View`], produces the [`GBuffer`] (view depth `t` and
//! (mesh, triangle) per pixel) by rasterizing every triangle in a wgpu render pipeline
//! (`shaders/depth.wgsl`), read back into the CPU's tiled layout. Pixel centres, the near plane
//! and the eye-space mapping are the CPU rasterizer's ([`crate::raster::edge::PixelRays`]);
//! coverage at triangle edges follows the GPU's rasterization rules, so pixels along eye-view
//! silhouettes may see another surface than on the CPU (the tests mask them).

use super::{Gpu, context};
use crate::error::{Error, Result};
use crate::raster::tiles::TiledBuffer;
use crate::raster::{GBuffer, GPixel, View};
use crate::scene::Scene;

const T_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rg32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

pub(super) fn pipeline(device: &wgpu::Device, module: &wgpu::ShaderModule) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("depth"),
        layout: None,
        vertex: wgpu::VertexState { module, entry_point: Some("vs"), compilation_options: Default::default(), buffers: &[] },
        primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Greater),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(T_FORMAT.into()), Some(ID_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct CameraU {
    eye: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    forward: [f32; 4],
    scale: [f32; 4],
}

/// Depth pass on the GPU: the scene's triangles into a [`GBuffer`] (and the number of pixels
/// covered, as the CPU pass reports it: here the pixels hit, since the GPU does not count
/// fragments).
pub fn rasterize(scene: &Scene, view: &View) -> Result<(GBuffer, u64)> {
    rasterize_timed(scene, view).map(|(g, n, _)| (g, n))
}

/// [`rasterize`], also returning the pass's GPU time (timestamp queries; `None` where the
/// adapter has none).
pub fn rasterize_timed(scene: &Scene, view: &View) -> Result<(GBuffer, u64, Option<std::time::Duration>)> {
    let gpu = context()?;
    let (t, ids, time) = render(gpu, scene, view)?;
    let (w, h) = (view.width, view.height);
    let mut pixels = TiledBuffer::new(w, h, GPixel::EMPTY);
    let mut hits = 0u64;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let (mesh, tri) = (ids[2 * i], ids[2 * i + 1]);
            if mesh != u32::MAX {
                hits += 1;
                let k = pixels.index(x, y);
                pixels.data[k] = GPixel { t: t[i], mesh, tri };
            }
        }
    }
    Ok((GBuffer { width: w, height: h, pixels }, hits, time))
}

/// Renders the depth pass; returns row-major `t`, `(mesh, tri)` pairs and the GPU time.
fn render(gpu: &Gpu, scene: &Scene, view: &View) -> Result<(Vec<f32>, Vec<u32>, Option<std::time::Duration>)> {
    let (w, h) = (view.width, view.height);
    let dev = &gpu.device;
    let lim = dev.limits().max_texture_dimension_2d;
    if w > lim || h > lim {
        return Err(Error::invalid(format!("GPU backend: {w}x{h} exceeds the adapter's largest texture ({lim} px)")));
    }
    let mut verts: Vec<[f32; 4]> = Vec::new();
    let mut ids: Vec<[u32; 2]> = Vec::new();
    for (mi, m) in scene.meshes.iter().enumerate() {
        for (ti, tri) in m.indices.iter().enumerate() {
            for &v in tri {
                let p = m.positions[v as usize];
                verts.push([p.x, p.y, p.z, 1.0]);
            }
            ids.push([mi as u32, ti as u32]);
        }
    }
    let th = (scene.camera.fov_y as f64).to_radians() * 0.5;
    let ty = th.tan();
    let tx = ty * w as f64 / h as f64;
    let f4 = |v: glam::DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    let cam = CameraU {
        eye: [view.eye.x, view.eye.y, view.eye.z, view.near as f32],
        right: f4(view.right),
        up: f4(view.up),
        forward: f4(view.forward),
        scale: [(1.0 / tx) as f32, (1.0 / ty) as f32, 0.0, 0.0],
    };
    let ubuf = gpu.uniform("camera", bytemuck::bytes_of(&cam));
    let vbuf = gpu.storage("vertices", bytemuck::cast_slice(&verts));
    let ibuf = gpu.storage("ids", bytemuck::cast_slice(&ids));
    let size = wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 };
    let tex = |label: &str, format| {
        dev.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        })
    };
    let (t_tex, id_tex, d_tex) = (tex("t", T_FORMAT), tex("id", ID_FORMAT), tex("depth", DEPTH_FORMAT));
    let (t_view, id_view, d_view) =
        (t_tex.create_view(&Default::default()), id_tex.create_view(&Default::default()), d_tex.create_view(&Default::default()));
    let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("depth"),
        layout: &gpu.depth.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: ubuf.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: vbuf.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 2, resource: ibuf.as_entire_binding() },
        ],
    });
    let queries = gpu
        .timestamps
        .then(|| dev.create_query_set(&wgpu::QuerySetDescriptor { label: Some("depth time"), ty: wgpu::QueryType::Timestamp, count: 2 }));
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let color = |view, clear: wgpu::Color| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: wgpu::StoreOp::Store },
            })
        };
        let miss = u32::MAX as f64;
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("depth"),
            color_attachments: &[
                color(&t_view, wgpu::Color { r: f64::INFINITY, g: 0.0, b: 0.0, a: 0.0 }),
                color(&id_view, wgpu::Color { r: miss, g: miss, b: 0.0, a: 0.0 }),
            ],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &d_view,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(0.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            timestamp_writes: queries.as_ref().map(|q| wgpu::RenderPassTimestampWrites {
                query_set: q,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            }),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if !verts.is_empty() {
            pass.set_pipeline(&gpu.depth);
            pass.set_bind_group(0, &bind, &[]);
            pass.draw(0..verts.len() as u32, 0..1);
        }
    }
    // Rows padded to 256 bytes for the copy.
    let copy = |enc: &mut wgpu::CommandEncoder, tex: &wgpu::Texture, bpp: u32| {
        let row = (w * bpp).div_ceil(256) * 256;
        let buf = gpu.readback_buffer(row as u64 * h as u64);
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo { texture: tex, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
            wgpu::TexelCopyBufferInfo {
                buffer: &buf,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
            },
            size,
        );
        (buf, row as usize)
    };
    let (tb, trow) = copy(&mut enc, &t_tex, 4);
    let (ib, irow) = copy(&mut enc, &id_tex, 8);
    let tread = queries.as_ref().map(|q| super::resolve_timestamps(gpu, &mut enc, q, 2));
    gpu.queue.submit([enc.finish()]);
    let (tbytes, ibytes) = (gpu.read(&tb)?, gpu.read(&ib)?);
    let time = match tread {
        Some(r) => super::read_timestamps(gpu, &r)?.first().copied(),
        None => None,
    };
    let mut t = Vec::with_capacity((w * h) as usize);
    let mut id = Vec::with_capacity((w * h) as usize * 2);
    for y in 0..h as usize {
        t.extend(bytemuck::pod_collect_to_vec::<u8, f32>(&tbytes[y * trow..y * trow + w as usize * 4]));
        id.extend(bytemuck::pod_collect_to_vec::<u8, u32>(&ibytes[y * irow..y * irow + w as usize * 8]));
    }
    Ok((t, id, time))
}
