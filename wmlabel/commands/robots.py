from __future__ import annotations

import typer


def main(
    name: str | None = typer.Argument(None, help="Profile name or profile .toml; omit to list profiles."),
) -> None:
    """List robot profiles, or show one profile's joints, limits and gains."""
    from wmlabel.robots import get_profile, list_profiles
    from wmlabel.tables import print_table

    if name is None:
        rows = [
            (n, get_profile(n).num_dof, f"{get_profile(n).total_mass_kg:.2f}", get_profile(n).description)
            for n in list_profiles()
        ]
        print_table("robot profiles", ["name", "joints", "mass_kg", "description"], rows)
        return
    p = get_profile(name)
    rows = [
        (
            i,
            j,
            f"{lo:+.3f}",
            f"{hi:+.3f}",
            f"{p.default_pose_rad[i]:+.3f}",
            f"{p.kp_nm_rad[i]:.2f}",
            f"{p.kd_nm_s_rad[i]:.3f}",
            f"{p.effort_limit_nm[i]:.0f}",
            p.joint_parent[j] or "-",
        )
        for i, (j, (lo, hi)) in enumerate(zip(p.joint_names, p.joint_limits_rad))
    ]
    print_table(
        f"{p.name}: {p.description} ({p.total_mass_kg:.2f} kg)",
        ["#", "joint", "lower_rad", "upper_rad", "default_rad", "kp_nm_rad", "kd_nm_s_rad", "effort_nm", "parent"],
        rows,
    )
