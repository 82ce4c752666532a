#!/bin/sh
# On the simulated board, cut the power after every single EEPROM byte of a calibration save
# (the harness stops the CPU the moment byte n is written) and check that the board always
# boots with a valid calibration: the old one while the save is unfinished, the new one once
# its last byte (the first magic byte, written last) is in; never garbage or none.
# Exhaustive: every run starts from the same EEPROM image, and n counts up from 1 until a save
# completes before its n-th byte, so n - 1 is the number of bytes the save really writes and
# every one of them has been cut after. Two saves: into the blank second slot (a whole record)
# and over the older of two records (only the bytes that differ, its magic byte erased first).
# usage: test_sim_powercut.sh firmware.elf host_dir
elf=$1
sim=build/sim/marg-sim
name=test_sim_power_cut_at_every_byte_of_a_save_keeps_a_calibration
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

fail() {
    echo "FAIL $name: $1"
    [ -f "$tmp/out" ] && sed 's/^/  /' "$tmp/out" | tail -20
    exit 0
}

# "4,5,6" as the board prints an offset: "4.000,5.000,6.000"
printed() {
    echo "$1" | sed 's/\([0-9]\)\(,\|$\)/\1.000\2/g'
}

# store image a,b,c: boot on the EEPROM image and store the magnetometer offset a b c
store() {
    cat > "$tmp/set.scn" <<SCN
board imu=mpu9250 errors=ideal
expect 2 @boot
send stream off
expect 1 = stream off
send cal mag set offset $(echo "$2" | tr , ' ')
expect 2 = cal mag offset ${2%%,*}.0000
SCN
    "$sim" --quiet --scenario "$tmp/set.scn" --eeprom "$1" "$elf" > "$tmp/out" 2>&1 ||
        fail "cannot store the offset $2"
}

# cut_every_byte image old new: the save of the offset new over the image, cut after byte n for
# every n; the number of bytes the save writes into $count
cut_every_byte() {
    new=$(printed "$3")
    n=1
    while :; do
        [ $n -le 400 ] || fail "the save of $3 never completed"
        cp "$1" "$tmp/e.bin"
        cat > "$tmp/cut.scn" <<SCN
board imu=mpu9250 errors=ideal
expect 2 @boot
send stream off
expect 1 = stream off
cut_power_after_eeprom_writes $n
send cal mag set offset $(echo "$3" | tr , ' ')
expect_line 3 (^@boot .* cal=loaded )|(^= cal mag offset ${3%%,*}\.0000)
cut_power_after_eeprom_writes 0
send stream off
send cal show
expect_line 2 ^= cal mag offset=
SCN
        "$sim" --scenario "$tmp/cut.scn" --eeprom "$tmp/e.bin" "$elf" > "$tmp/out" 2>&1 ||
            fail "save of $3 cut after $n byte(s): the scenario failed"
        if grep -q "cal=invalid\|cal=none" "$tmp/out"; then
            fail "save of $3 cut after $n byte(s): no valid calibration"
        fi
        shown=$(sed -n 's/.*= cal mag offset=\([-0-9.]*,[-0-9.]*,[-0-9.]*\) .*/\1/p' "$tmp/out" |
                tail -1)
        if ! grep -q "power cut after EEPROM byte write $n\$" "$tmp/out"; then
            # the save wrote fewer than n bytes: complete, the new calibration in force
            [ "$shown" = "$new" ] || fail "the completed save of $3 shows $shown"
            count=$((n - 1))
            [ "$count" -ge 1 ] || fail "the save of $3 wrote no byte"
            return
        fi
        # the old calibration until the last byte, the new one after it: which byte is the
        # last is known once the loop ends (check_shown)
        echo "$n $shown" >> "$tmp/shown"
        n=$((n + 1))
    done
}

# every cut but the last byte's shows the old offset, the last one the new
check_shown() {
    old=$(printed "$1")
    new=$(printed "$2")
    [ "$(wc -l < "$tmp/shown")" -eq "$count" ] || fail "not every byte of the save of $2 cut"
    while read -r n shown; do
        if [ "$n" -lt "$count" ]; then want=$old; else want=$new; fi
        [ "$shown" = "$want" ] ||
            fail "save of $2 cut after $n of $count bytes: offset $shown, expected $want"
    done < "$tmp/shown"
    rm -f "$tmp/shown"
}

# the images: offset 1 2 3 alone (slot 0; slot 1 blank), then 4 5 6 over it (slot 1, newer)
store "$tmp/a.img" 1,2,3
cp "$tmp/a.img" "$tmp/b.img"
store "$tmp/b.img" 4,5,6

cut_every_byte "$tmp/a.img" 1,2,3 4,5,6
check_shown 1,2,3 4,5,6
whole=$count
cut_every_byte "$tmp/b.img" 4,5,6 7,8,9
check_shown 4,5,6 7,8,9
echo "PASS $name (cut after each byte: $whole of a save into a blank slot, $count of one" \
     "over the older record)"
