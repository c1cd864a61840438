"""Independent FLAME linear blend skinning in numpy (float64), written from the
published FLAME / SMPL formulation as the smplx package implements it
(smplx/lbs.py: lbs, batch_rodrigues, batch_rigid_transform; body_models.py:
FLAME.forward). Nothing here is shared with the C++ code.

usage: flame_lbs_reference.py model.npz params.npz out.npz
params: shape (N, S), expression (N, E), pose (N, 5, 3) axis-angle in the
FLAME order (global, neck, jaw, left eye, right eye).
out: vertices (N, V, 3), joints (N, 5, 3).
"""
import sys

import numpy as np


def rodrigues(rvec):
    """(N, 3) axis-angle -> (N, 3, 3): R = I + sin(t) K + (1 - cos(t)) K^2 with K of the unit axis."""
    angle = np.linalg.norm(rvec, axis=1)
    axis = np.zeros_like(rvec)
    nz = angle > 0
    axis[nz] = rvec[nz] / angle[nz, None]
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    s = np.sin(angle)[:, None, None]
    c = np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * k + (1 - c) * (k @ k)


def flame_lbs(model, shape, expression, pose):
    v_template = model["v_template"].astype(np.float64)
    shapedirs = model["shapedirs"].astype(np.float64)
    n_shape, n_expr = shape.shape[1], expression.shape[1]
    dirs = np.concatenate([shapedirs[:, :, :n_shape], shapedirs[:, :, 300:300 + n_expr]], axis=2)
    coeffs = np.concatenate([shape, expression], axis=1)
    v_shaped = v_template[None] + np.einsum("nl,vkl->nvk", coeffs, dirs)
    j_reg = model["J_regressor"].astype(np.float64)
    joints = np.einsum("jv,nvk->njk", j_reg, v_shaped)

    n = pose.shape[0]
    rot = rodrigues(pose.reshape(-1, 3)).reshape(n, -1, 3, 3)
    posedirs = model["posedirs"].astype(np.float64)
    posedirs = posedirs.reshape(-1, posedirs.shape[-1]).T  # (36, V*3), as smplx
    pose_feature = (rot[:, 1:] - np.eye(3)).reshape(n, -1)
    v_posed = v_shaped + (pose_feature @ posedirs).reshape(n, -1, 3)

    parents = model["kintree_table"][0].astype(np.int64).copy()
    parents[0] = -1
    n_joints = joints.shape[1]
    chain = []
    for i in range(n_joints):
        t = np.zeros((n, 4, 4))
        t[:, :3, :3] = rot[:, i]
        t[:, :3, 3] = joints[:, i] - (joints[:, parents[i]] if i > 0 else 0)
        t[:, 3, 3] = 1
        chain.append(t if i == 0 else chain[parents[i]] @ t)
    g = np.stack(chain, axis=1)  # (N, J, 4, 4)
    posed_joints = g[:, :, :3, 3].copy()
    a = g.copy()
    a[:, :, :3, 3] -= np.einsum("njab,njb->nja", g[:, :, :3, :3], joints)
    weights = model["weights"].astype(np.float64)
    t_vert = np.einsum("vj,njab->nvab", weights, a)
    homo = np.concatenate([v_posed, np.ones(v_posed.shape[:2] + (1,))], axis=2)
    verts = np.einsum("nvab,nvb->nva", t_vert, homo)[:, :, :3]
    return verts, posed_joints


def main():
    model = np.load(sys.argv[1])
    params = np.load(sys.argv[2])
    verts, joints = flame_lbs(model, params["shape"].astype(np.float64),
                              params["expression"].astype(np.float64),
                              params["pose"].astype(np.float64))
    np.savez(sys.argv[3], vertices=verts, joints=joints)


if __name__ == "__main__":
    main()
