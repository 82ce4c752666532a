#!/bin/sh
# The scenario steps that the fault schedules lean on fail when they should: expect_same on a
# calibration that changed since its capture, check_oled and check_reg on a state they do not
# see; and pass on the same things unchanged.
# usage: test_sim_steps.sh firmware.elf host_dir
elf=$1
sim=build/sim/marg-sim
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# run <name> <PASS|FAIL> <text the verdict line must hold>: the scenario on stdin
run() {
    cat > "$tmp/$1.scn"
    "$sim" --quiet --scenario "$tmp/$1.scn" "$elf" > "$tmp/$1.out" 2>&1
    if grep -q "^$2 $1.scn" "$tmp/$1.out" && grep "^$2 " "$tmp/$1.out" | grep -q -- "$3"; then
        echo "PASS test_sim_steps_$1"
    else
        echo "FAIL test_sim_steps_$1: expected $2 with '$3'"
        sed 's/^/  /' "$tmp/$1.out"
    fi
}

run expect_same_passes_on_the_same_lines PASS "" <<'SCN'
expect 2 @boot
send decl 3
expect 1 = decl 3.00
send cal show
capture cal 0.3 ^= (cal|decl)
hold 0.5
send cal show
expect_same cal 0.3
SCN

run expect_same_fails_on_a_changed_line FAIL "expect_same cal: line 5 of 5 is '= decl 4.00', captured: '= decl 3.00'" <<'SCN'
expect 2 @boot
send decl 3
expect 1 = decl 3.00
send cal show
capture cal 0.3 ^= (cal|decl)
send decl 4
expect 1 = decl 4.00
send cal show
expect_same cal 0.3
SCN

run expect_same_fails_on_a_missing_line FAIL "is '(none)'" <<'SCN'
expect 2 @boot
send cal show
capture cal 0.3 ^= (cal|decl)
send info
expect_same cal 0.3
SCN

run check_oled_fails_on_a_lit_display FAIL "check_oled dark: the display is on" <<'SCN'
expect 2 @boot
hold 2
check_oled lit
check_oled dark
SCN

run check_reg_fails_on_another_value FAIL "check_reg imu 0x75: 0x71, expected 0x73" <<'SCN'
expect 2 @boot
check_reg imu 0x75 0x71
check_reg imu 0x75 0x70 mask=0xf0
check_reg imu 0x75 0x73
SCN
