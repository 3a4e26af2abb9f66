"""The catalogue: named base styles (a salon menu), one function per style family.

Seeds are assigned in catalogue order, so a new style goes at the end of its family and the
order of the families is fixed.
"""

from __future__ import annotations

from dataclasses import replace

from .params import StyleParams


class _Menu:
    """The styles added so far, in order."""

    def __init__(self) -> None:
        self.styles: list[StyleParams] = []

    def add(self, name: str, base: StyleParams | None = None, **kw) -> StyleParams:
        s = replace(base, name=name, **kw) if base is not None else StyleParams(name=name, **kw)
        self.styles.append(s)
        return s


def _short(menu: _Menu) -> tuple[StyleParams, StyleParams]:
    """Very short and short cuts (buzz, crew, crops, quiff, ...); returns crew cut, slick back."""
    add = menu.add
    buzz = add("buzz_cut", length_mm=5.0, lift_mm=2.0, gravity=0.0, stiffness_mm=200,
               volume_mm=0.3, hug=0.8, noise=0.2, length_noise=0.1)
    add("buzz_receding", buzz, receding_mm=28.0, bald_crown_mm=0.0)
    crew = add("crew_cut", length_mm=16.0, length_top_mm=14.0, length_fringe_mm=10.0,
               length_sides_mm=-8.0, length_nape_mm=-9.0, length_back_mm=-5.0, lift_mm=4.0,
               lift_top_mm=8.0, gravity=0.15, stiffness_mm=80, volume_mm=1.5, hug=0.5,
               whorl=1.0)
    add("crew_cut_side_part", crew, parting="left", length_top_mm=22.0, lift_top_mm=5.0)
    add("ivy_league", crew, parting="right", length_top_mm=34.0, length_fringe_mm=30.0,
        lift_top_mm=6.0, gravity=0.25, volume_mm=3.0)
    add("caesar_cut", crew, length_mm=20.0, length_top_mm=10.0, length_fringe_mm=6.0,
        flow="forward", flow_weight=1.5, lift_top_mm=3.0, fringe="straight", fringe_y_mm=78.0)
    add("french_crop", crew, length_top_mm=24.0, length_fringe_mm=20.0, flow="forward",
        flow_weight=1.5, fringe="straight", fringe_y_mm=72.0, clump_count=700,
        clump_strength=0.25, lift_top_mm=5.0)
    add("textured_crop", crew, length_mm=22.0, length_top_mm=34.0, length_fringe_mm=24.0,
        flow="forward", flow_weight=1.2, lift_top_mm=10.0, noise=0.8, clump_count=600,
        clump_strength=0.35, gravity=0.25, fringe="straight", fringe_y_mm=66.0)
    add("messy_spiky", crew, length_mm=26.0, length_top_mm=30.0, lift_mm=14.0, lift_top_mm=30.0,
        gravity=0.05, noise=1.2, clump_count=260, clump_strength=0.7, volume_mm=3.0)
    add("side_part_short_left", crew, parting="left", length_mm=30.0, length_top_mm=35.0,
        length_fringe_mm=35.0, length_sides_mm=-14.0, length_nape_mm=-16.0, lift_top_mm=6.0,
        gravity=0.3, volume_mm=4.0, hug=0.7)
    add("side_part_short_right", crew, parting="right", length_mm=30.0, length_top_mm=35.0,
        length_fringe_mm=35.0, length_sides_mm=-14.0, length_nape_mm=-16.0, lift_top_mm=6.0,
        gravity=0.3, volume_mm=4.0, hug=0.7)
    slick = add("slick_back_short", crew, parting="slick_back", length_mm=45.0,
                length_top_mm=45.0, length_fringe_mm=50.0, length_sides_mm=-28.0,
                length_nape_mm=-30.0, length_back_mm=-10.0, lift_mm=2.0, lift_top_mm=3.0,
                gravity=0.3, volume_mm=3.0, hug=1.0, stiffness_mm=70, noise=0.15, comb_mm=50.0)
    add("slick_back_long", slick, length_mm=120.0, length_top_mm=40.0, length_fringe_mm=50.0,
        length_sides_mm=-20.0, length_nape_mm=-10.0, gravity=0.9, stiffness_mm=50,
        volume_mm=5.0, hem_y_mm=-70.0, tip_in_mm=10.0)
    add("quiff", crew, length_mm=18.0, length_top_mm=45.0, length_fringe_mm=85.0,
        length_sides_mm=-8.0, length_nape_mm=-8.0, parting="slick_back", flow_weight=0.5,
        lift_mm=3.0, lift_fringe_mm=40.0, lift_top_mm=8.0, gravity=0.1, volume_mm=10.0,
        stiffness_mm=100, hug=0.8, clump_count=400, clump_strength=0.3, comb_mm=25.0,
        flow_hold=0.9)
    add("pompadour", crew, length_mm=20.0, length_top_mm=65.0, length_fringe_mm=95.0,
        length_sides_mm=-10.0, length_nape_mm=-10.0, parting="slick_back", flow_weight=0.6,
        lift_mm=3.0, lift_fringe_mm=45.0, lift_top_mm=18.0, gravity=0.2, volume_mm=18.0,
        stiffness_mm=110, hug=0.8, comb_mm=30.0, flow_hold=1.0)
    return crew, slick


def _undercuts(menu: _Menu, crew: StyleParams, slick: StyleParams) -> None:
    """Undercuts, mohawks, receding and shaved-side cuts."""
    add = menu.add
    add("undercut_long_top", crew, length_mm=90.0, length_top_mm=50.0, length_fringe_mm=60.0,
        undercut_y_mm=80.0, parting="left", part_x_mm=26.0, gravity=0.9, stiffness_mm=45,
        volume_mm=5.0, lift_top_mm=5.0, hem_y_mm=None)
    add("undercut_slick_back", slick, length_mm=90.0, length_top_mm=20.0, length_fringe_mm=40.0,
        undercut_y_mm=80.0, gravity=0.35, volume_mm=5.0)
    add("undercut_side_part", crew, length_mm=45.0, length_top_mm=20.0, length_fringe_mm=30.0,
        undercut_y_mm=78.0, parting="right", part_x_mm=28.0, gravity=0.4, volume_mm=5.0,
        lift_top_mm=7.0, hug=0.6)
    add("mohawk_strip", crew, length_mm=60.0, length_top_mm=20.0, length_fringe_mm=-10.0,
        length_nape_mm=-20.0, mohawk_halfwidth_mm=22.0, lift_mm=60.0, lift_top_mm=60.0,
        gravity=0.02, stiffness_mm=300, whorl=0.0, flow="back", flow_weight=0.3,
        volume_mm=1.0, hug=0.0, clump_count=120, clump_strength=0.6, noise=0.3)
    add("mohawk_short", crew, length_mm=30.0, length_top_mm=10.0, mohawk_halfwidth_mm=30.0,
        lift_mm=20.0, lift_top_mm=25.0, gravity=0.05, whorl=0.0, volume_mm=1.0, hug=0.0,
        flow="up", flow_weight=1.0,
        clump_count=250, clump_strength=0.4)
    add("faux_hawk", crew, length_mm=12.0, length_top_mm=45.0, length_fringe_mm=40.0,
        length_sides_mm=-4.0, lift_mm=3.0, lift_top_mm=12.0, gravity=0.05, whorl=0.1,
        flow="up", flow_weight=1.6, clump_count=400, clump_strength=0.4, volume_mm=2.0,
        comb_mm=15.0, flow_hold=0.7)
    add("receding_short", crew, receding_mm=32.0, length_top_mm=8.0, parting="none",
        flow="back", flow_weight=0.6)
    add("receding_crown_bald", crew, receding_mm=40.0, bald_crown_mm=48.0, length_mm=14.0,
        length_top_mm=4.0, flow="back", flow_weight=0.5)
    add("shaved_side_long", StyleParams(), length_mm=170.0, length_sides_mm=-30.0,
        shaved_side="right", shave_y_mm=118.0, parting="none", flow="left", flow_weight=2.5,
        whorl=0.2,
        gravity=1.1, stiffness_mm=40, volume_mm=5.0, hem_y_mm=-110.0)


def _curly_short(menu: _Menu, crew: StyleParams) -> None:
    """Short curls and coils (afros)."""
    add = menu.add
    add("short_curly", crew, length_mm=30.0, length_top_mm=20.0, length_fringe_mm=10.0,
        length_sides_mm=-10.0, length_nape_mm=-12.0, lift_mm=10.0, lift_top_mm=14.0,
        gravity=0.2, volume_mm=6.0, curl_radius_mm=4.5, curl_pitch_mm=14.0, curl_start_mm=3.0,
        clump_count=500, clump_strength=0.45)
    add("coily_short", crew, length_mm=16.0, length_top_mm=6.0, length_fringe_mm=0.0,
        length_sides_mm=-4.0, length_nape_mm=-6.0, lift_mm=25.0, lift_top_mm=25.0,
        gravity=0.02, volume_mm=2.0, curl_radius_mm=2.2, curl_pitch_mm=5.0, curl_start_mm=1.0,
        curl_growth=0.2, clump_count=900, clump_strength=0.35, hug=0.0, whorl=0.1)
    afro = add("afro", crew, length_mm=80.0, length_top_mm=25.0, length_fringe_mm=-25.0,
               length_sides_mm=-5.0, length_nape_mm=-35.0, lift_mm=60.0, lift_top_mm=80.0,
               gravity=0.12, stiffness_mm=90, volume_mm=4.0, hug=0.0, whorl=0.0,
               curl_radius_mm=3.5, curl_pitch_mm=8.0, curl_start_mm=2.0, curl_growth=0.3,
               clump_count=900, clump_strength=0.35, noise=0.5)
    add("afro_large", afro, length_mm=105.0, length_top_mm=30.0, length_fringe_mm=-30.0,
        length_nape_mm=-50.0, curl_radius_mm=4.0, curl_pitch_mm=9.0)


def _bobs(menu: _Menu, crew: StyleParams) -> None:
    """Ear length, pixies, bobs and lobs."""
    add = menu.add
    ear = StyleParams(length_mm=160.0, length_nape_mm=-20.0, hem_y_mm=-15.0, gravity=1.0,
                      stiffness_mm=40.0, volume_mm=5.0, hug=0.6)
    add("bowl_cut", ear, fringe="straight", fringe_y_mm=55.0, parting="none", whorl=0.8)
    add("ear_length_centre_part", ear, parting="centre", hem_y_mm=-25.0, volume_mm=6.0)
    add("ear_length_side_part_wavy", ear, parting="left", hem_y_mm=-25.0, curl_radius_mm=4.0,
        curl_pitch_mm=45.0, clump_count=300, clump_strength=0.3)
    pixie = add("pixie", crew, length_mm=40.0, length_top_mm=40.0, length_fringe_mm=55.0,
                length_sides_mm=-20.0, length_nape_mm=-26.0, length_back_mm=-10.0,
                parting="left", part_x_mm=30.0, fringe="side_swept", fringe_side="right",
                fringe_y_mm=48.0, gravity=0.5, stiffness_mm=50, volume_mm=5.0, lift_top_mm=8.0,
                hug=0.7, clump_count=350, clump_strength=0.3)
    add("pixie_curly", pixie, fringe="none", length_top_mm=30.0, curl_radius_mm=5.0,
        curl_pitch_mm=16.0, curl_start_mm=6.0, clump_count=450, clump_strength=0.45,
        lift_top_mm=12.0, volume_mm=8.0)
    bob = StyleParams(length_mm=300.0, length_nape_mm=-40.0, hem_y_mm=-95.0, gravity=1.1,
                      stiffness_mm=38.0, volume_mm=6.0, hug=0.6, parting="centre", tip_in_mm=10.0,
                      clump_count=260, clump_strength=0.2)
    add("bob_chin", bob)
    add("bob_chin_fringe", bob, fringe="straight", parting="none")
    add("bob_chin_fringe_wavy", bob, fringe="straight", parting="none", curl_radius_mm=5.0,
        curl_pitch_mm=50.0, volume_mm=8.0, clump_strength=0.3)
    add("bob_chin_side_part", bob, parting="right", part_x_mm=34.0)
    add("bob_asymmetric", bob, parting="left", part_x_mm=34.0, hem_y_mm=-80.0, hem_tilt=0.35)
    add("bob_a_line", bob, hem_y_mm=-80.0, hem_front_mm=45.0, length_nape_mm=-120.0)
    add("bob_stacked_short_nape", bob, hem_y_mm=-75.0, hem_front_mm=25.0,
        length_nape_mm=-230.0, length_back_mm=-140.0, parting="left", volume_mm=8.0)
    add("bob_curly", bob, hem_y_mm=-80.0, curl_radius_mm=7.0, curl_pitch_mm=24.0,
        curl_start_mm=12.0, volume_mm=10.0, clump_count=400, clump_strength=0.45)
    add("bob_side_swept_fringe", bob, parting="left", fringe="side_swept", fringe_side="right")
    lob = replace(bob, length_mm=340.0, hem_y_mm=-160.0)
    add("lob_centre_part", lob)
    add("lob_wavy_side_part", lob, parting="left", curl_radius_mm=6.0, curl_pitch_mm=55.0,
        volume_mm=8.0, clump_strength=0.3)
    add("lob_curtain_fringe", lob, fringe="curtain", fringe_y_mm=52.0)


def _shoulder(menu: _Menu) -> None:
    """Shoulder length."""
    add = menu.add
    sh = StyleParams(length_mm=360.0, length_nape_mm=-30.0, hem_y_mm=-215.0, gravity=1.2,
                     stiffness_mm=36.0, volume_mm=7.0, hug=0.6, parting="centre",
                     clump_count=300, clump_strength=0.2)
    add("shoulder_straight_centre", sh)
    add("shoulder_straight_curtain_fringe", sh, fringe="curtain")
    add("shoulder_blunt_fringe", sh, fringe="straight", parting="none")
    add("shoulder_wavy_side_part", sh, parting="left", curl_radius_mm=6.0, curl_pitch_mm=60.0,
        volume_mm=9.0, clump_strength=0.3)
    add("shoulder_curly", sh, curl_radius_mm=9.0, curl_pitch_mm=26.0, curl_start_mm=20.0,
        volume_mm=14.0, clump_count=450, clump_strength=0.45, hem_y_mm=-190.0,
        gravity=0.9, lift_mm=8.0)
    add("shoulder_layered", sh, length_top_mm=-120.0, length_fringe_mm=-150.0,
        length_crown_mm=-60.0, hem_y_mm=-240.0, length_mm=330.0, volume_mm=10.0,
        parting="right", clump_strength=0.35)


def _long(menu: _Menu) -> StyleParams:
    """Long, mid-back and waist length; returns the long base."""
    add = menu.add
    lg = StyleParams(length_mm=560.0, length_nape_mm=-20.0, hem_y_mm=-340.0, gravity=1.3,
                     stiffness_mm=35.0, volume_mm=7.0, hug=0.6, parting="centre",
                     clump_count=320, clump_strength=0.2)
    add("long_straight_centre", lg)
    add("long_straight_side_part", lg, parting="left", part_x_mm=36.0)
    add("long_layered", lg, length_top_mm=-220.0, length_fringe_mm=-260.0,
        length_crown_mm=-120.0, length_sides_mm=-80.0, hem_y_mm=None, hem_v_mm=0.0,
        volume_mm=10.0, clump_strength=0.35, parting="right")
    add("long_wavy_side_part", lg, parting="right", curl_radius_mm=7.0, curl_pitch_mm=70.0,
        volume_mm=10.0, clump_strength=0.35, curl_growth=0.8)
    add("long_wavy_centre", lg, curl_radius_mm=6.0, curl_pitch_mm=60.0, volume_mm=9.0,
        clump_strength=0.35)
    add("long_curly", lg, curl_radius_mm=9.0, curl_pitch_mm=28.0, curl_start_mm=30.0,
        volume_mm=16.0, clump_count=500, clump_strength=0.5, gravity=1.0, hem_y_mm=-300.0)
    add("long_coily", lg, length_mm=420.0, hem_y_mm=-230.0, curl_radius_mm=4.0,
        curl_pitch_mm=9.0, curl_start_mm=8.0, volume_mm=18.0, lift_mm=12.0, gravity=0.8,
        clump_count=700, clump_strength=0.4, parting="centre")
    add("ringlets", lg, length_mm=480.0, hem_y_mm=-260.0, curl_radius_mm=7.0,
        curl_pitch_mm=22.0, curl_start_mm=40.0, curl_growth=0.4, curl_phase_shared=1.0,
        clump_count=180, clump_strength=0.85, clump_ramp=0.3, volume_mm=10.0)
    add("long_blunt_fringe", lg, fringe="straight", parting="none")
    add("long_curtain_fringe", lg, fringe="curtain")
    add("long_side_swept_fringe", lg, parting="left", fringe="side_swept",
        fringe_side="right")
    add("long_slick_back", lg, parting="slick_back", hug=1.0, volume_mm=4.0, comb_mm=50.0)
    add("long_voluminous", lg, volume_mm=20.0, lift_mm=10.0, lift_top_mm=14.0, hug=0.2,
        curl_radius_mm=5.0, curl_pitch_mm=80.0, parting="left", clump_strength=0.3)
    add("long_sleek_flat", lg, volume_mm=2.0, hug=1.2, lift_mm=1.5, noise=0.1,
        clump_strength=0.1)
    add("mid_back_straight", lg, length_mm=680.0, hem_y_mm=-440.0)
    add("mid_back_wavy_side_part", lg, length_mm=680.0, hem_y_mm=-440.0, parting="left",
        curl_radius_mm=7.0, curl_pitch_mm=75.0, clump_strength=0.35, volume_mm=9.0)
    add("waist_straight", lg, length_mm=860.0, hem_y_mm=-560.0, hem_v_mm=20.0)
    add("waist_wavy", lg, length_mm=860.0, hem_y_mm=-560.0, curl_radius_mm=7.0,
        curl_pitch_mm=80.0, clump_strength=0.35, volume_mm=9.0)
    return lg


def _gathers(menu: _Menu, lg: StyleParams) -> None:
    """Ponytails, pigtails, buns and half-up styles."""
    add = menu.add
    pony = StyleParams(length_mm=400.0, gravity=1.2, stiffness_mm=35.0, volume_mm=2.0,
                       hug=0.8, gather="ponytail_high", tail_length_mm=300.0,
                       clump_count=260, clump_strength=0.25)
    add("ponytail_high", pony)
    add("ponytail_high_curly", pony, curl_radius_mm=8.0, curl_pitch_mm=26.0, curl_start_mm=0.0,
        clump_count=400, clump_strength=0.5, tail_flare=2.0)
    add("ponytail_high_fringe", pony, fringe="straight", length_fringe_mm=0.0)
    add("ponytail_low", pony, gather="ponytail_low", tail_length_mm=260.0)
    add("ponytail_low_curtain_fringe", pony, gather="ponytail_low", fringe="curtain",
        tail_length_mm=260.0)
    add("ponytail_side", pony, gather="ponytail_side", tail_length_mm=260.0)
    add("pigtails", pony, gather="pigtails", tail_length_mm=230.0, tail_flare=0.8)
    add("pigtails_curly", pony, gather="pigtails", tail_length_mm=180.0, curl_radius_mm=6.0,
        curl_pitch_mm=20.0, clump_count=420, clump_strength=0.5, tail_flare=1.5)
    add("bun_top", pony, gather="bun_top", tail_length_mm=360.0, tie_offset_mm=14.0)
    add("bun_top_fringe", pony, gather="bun_top", tail_length_mm=360.0, tie_offset_mm=14.0,
        fringe="straight")
    add("bun_low", pony, gather="bun_low", tail_length_mm=330.0, tie_offset_mm=14.0)
    hu = replace(lg, gather="half_up", tail_length_mm=380.0, gather_split_y_mm=60.0)
    add("half_up", hu)
    add("half_up_wavy", hu, curl_radius_mm=6.0, curl_pitch_mm=60.0, clump_strength=0.35)


def _catalogue() -> dict[str, StyleParams]:
    """The named base styles, family by family; seeds are assigned in order."""
    menu = _Menu()
    crew, slick = _short(menu)
    _undercuts(menu, crew, slick)
    _curly_short(menu, crew)
    _bobs(menu, crew)
    _shoulder(menu)
    _gathers(menu, _long(menu))
    return {s.name: replace(s, seed=i + 1) for i, s in enumerate(menu.styles)}


CATALOGUE: dict[str, StyleParams] = _catalogue()
